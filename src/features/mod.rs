//! Stage 2, features.
