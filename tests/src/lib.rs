//! Cross-process and multi-host tests of convey live in `tests/`.
