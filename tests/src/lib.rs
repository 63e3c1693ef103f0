//! Harness for the end-to-end tests: start the project's binaries as child processes, each
//! test in its own iceoryx2 domain, and reap them.
