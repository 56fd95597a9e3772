//! The `.ivga` container (placeholder until the container lands).
