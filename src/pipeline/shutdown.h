#pragma once
// SIGINT/SIGTERM handling for the daemon (systemd sends SIGTERM on stop).
//
// Why a flag and polling instead of a signalfd thread: the only async-signal-safe thing the
// handler does is store into lock-free atomics. The Runner's source loop checks the flag once
// per frame (so shutdown latency is at most one frame period plus the drain), stops the source,
// drains every ring, joins the threads and then returns to the caller, which writes the outputs
// in normal (non-signal) context. A second signal while draining restores the default action,
// so a hung drain can still be killed with another Ctrl-C.
//
// Thread-safety: thread-safe. install()/uninstall() at start-up/teardown from one thread.

#include "core/error.h"

namespace lumaslam::pipeline::shutdown {

// Installs the handlers for SIGINT and SIGTERM (sigaction, SA_RESTART off so blocking reads
// return EINTR and notice the flag). Idempotent.
Result<void> install();
// Restores the previous handlers.
void uninstall();
// True once SIGINT/SIGTERM arrived (or request() was called).
bool requested();
// The signal that arrived, 0 when none (or when request() was used).
int signalNumber();
// Programmatic stop with the same effect (e.g. `lumaslam run` with --frames N, tests).
void request();
// Clears the flag (tests; a daemon never needs it).
void reset();

}  // namespace lumaslam::pipeline::shutdown
