//! Shared helpers of hik's end-to-end and conformance tests.
