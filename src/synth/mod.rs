//! Procedural scans (placeholder).
