//! Shared helpers for Beeline's end-to-end tests (see `tests/tests/`).
