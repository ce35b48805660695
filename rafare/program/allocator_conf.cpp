// Linked into every rafare program (cmake/rafare_program), never into a library.
//
// jemalloc reads this symbol at start-up. glibc's malloc maps each large tensor
// fresh and page-faults it again every step (7-8 us per 4 KiB page in the VMs we
// run on); a jemalloc that keeps freed pages made a PyTorch training step 2x and
// MLP inference 9x faster. Never returning dirty pages trades resident memory for
// that speed; MALLOC_CONF in the environment still overrides these defaults.
extern "C" {
const char* malloc_conf = "dirty_decay_ms:-1,muzzy_decay_ms:-1";
}
