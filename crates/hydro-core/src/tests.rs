//! Controller-level tests (see below).
