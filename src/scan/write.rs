//! Scan writers (placeholder).
