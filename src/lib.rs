//! Host package for the workspace-level integration tests in `tests/` and the criterion
//! benches in `benches/`. It has no API of its own.
