//! End-to-end tests of the whole system live in `tests/`: a real server on a loopback
//! port, driven by the real `specula` binary.
