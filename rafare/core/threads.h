#pragma once
// Thread count of every program: the machine's cores unless told otherwise
// (LibTorch starts with 1 thread on our machines). Order of precedence:
// explicit n > 0, then $RAFARE_THREADS, then std::thread::hardware_concurrency().
namespace rafare {

// Sets OpenMP's (and so LibTorch's intra-op) thread count; returns the count set.
int set_thread_count(int n = 0);
int thread_count();

}  // namespace rafare
