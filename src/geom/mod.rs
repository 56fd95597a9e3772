//! Small geometric helpers shared by stages: point queries that more than
//! one stage needs (registration checks, normal estimation, baking).
//!
//! Input and output are plain `f64` points; nothing here reads files or
//! spawns threads. Memory bounds are given per helper.

pub mod nearest;
