#include "rafare/dist/dist_group.h"

#include <ATen/ATen.h>
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#ifdef RAFARE_WITH_NCCL
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#endif

#include <atomic>
#include <condition_variable>
#include <cstdlib>
#include <mutex>
#include <sstream>
#include <thread>

namespace rafare::dist {

namespace {

using Clock = std::chrono::steady_clock;
constexpr auto kBeat = std::chrono::milliseconds(500);
const std::string kPrefix = "rafare/";

std::string seconds(std::chrono::milliseconds t) {
  std::ostringstream s;
  s << static_cast<double>(t.count()) / 1000.0 << " s";
  return s.str();
}

std::vector<uint8_t> bytes(const std::string& s) { return {s.begin(), s.end()}; }
std::string text(const std::vector<uint8_t>& b) { return {b.begin(), b.end()}; }

bool loopback(const std::string& host) { return host == "localhost" || host.rfind("127.", 0) == 0 || host == "::1"; }

// The first line of a c10d message (they carry a C++ backtrace after it).
std::string first_line(const std::string& s) {
  const size_t nl = s.find('\n');
  return nl == std::string::npos ? s : s.substr(0, nl);
}

}  // namespace

bool nccl_available() {
#ifdef RAFARE_WITH_NCCL
  return true;
#else
  return false;
#endif
}

std::string resolve_backend(const std::string& backend, const std::string& device) {
  const bool cuda = device.rfind("cuda", 0) == 0;
  const bool have_nccl = nccl_available();
  if (backend == "auto") return cuda && have_nccl ? "nccl" : "gloo";
  if (backend == "gloo") return backend;
  if (backend == "nccl") {
    if (!have_nccl)
      throw DistError("train.dist_backend = 'nccl' but this LibTorch was built without NCCL (valid here: auto, gloo)");
    if (!cuda) throw DistError("train.dist_backend = 'nccl' needs runtime.device = cuda, found '" + device + "'");
    return backend;
  }
  throw DistError("train.dist_backend = '" + backend + "': expected one of auto, gloo, nccl");
}

struct DistGroup::Impl {
  c10::intrusive_ptr<c10d::Store> store;       // the run's keys (a PrefixStore over the TCPStore)
  c10::intrusive_ptr<c10d::TCPStore> tcp;      // kept alive: rank 0 may host the server in it
  bool hosts_store = false;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> gloo;
#ifdef RAFARE_WITH_NCCL
  c10::intrusive_ptr<c10d::ProcessGroupNCCL> nccl;
#endif
  at::Device device{at::kCPU};

  // Heartbeat: its own store client, so that a busy main thread never delays it.
  c10::intrusive_ptr<c10d::Store> beat_store;
  std::thread beat;
  std::mutex mu;
  std::condition_variable cv;
  bool stop = false;

  template <class F>
  void run(F&& f) {
#ifdef RAFARE_WITH_NCCL
    if (nccl) return f(*nccl);
#endif
    f(*gloo);
  }

  void stop_heartbeat() {
    {
      std::lock_guard<std::mutex> lock(mu);
      stop = true;
    }
    cv.notify_all();
    if (beat.joinable()) beat.join();
  }
};

DistGroup::DistGroup(DistEnv env, DistGroupOptions options)
    : env_(std::move(env)), options_(std::move(options)), impl_(std::make_unique<Impl>()) {}

std::shared_ptr<DistGroup> DistGroup::connect(const DistEnv& env, const DistGroupOptions& options) {
  std::shared_ptr<DistGroup> g(new DistGroup(env, options));
  Impl& m = *g->impl_;
  g->backend_ = resolve_backend(options.backend, options.device);
  m.device = at::Device(options.device);
  const std::string where = env.master_addr + ":" + std::to_string(env.master_port);
  const char* agent = std::getenv("TORCHELASTIC_USE_AGENT_STORE");
  const bool agent_store = agent && std::string(agent) == "True";
  const char* attempt = std::getenv("TORCHELASTIC_RESTART_COUNT");
  const std::string prefix = agent_store ? "/worker/attempt_" + std::string(attempt ? attempt : "0") + "/" : "";

  c10d::TCPStoreOptions so;
  so.port = static_cast<uint16_t>(env.master_port);
  so.isServer = env.rank == 0 && !agent_store;
  so.numWorkers = c10::nullopt;
  so.waitWorkers = false;  // joining is counted below, with a message that says how far it got
  so.timeout = options.timeout;
  m.hosts_store = so.isServer;
  try {
    m.tcp = c10::make_intrusive<c10d::TCPStore>(env.master_addr, so);
    m.store = c10::make_intrusive<c10d::PrefixStore>(prefix + kPrefix, m.tcp);
    c10d::TCPStoreOptions co = so;
    co.isServer = false;
    m.beat_store = c10::make_intrusive<c10d::PrefixStore>(
        prefix + kPrefix, c10::make_intrusive<c10d::TCPStore>(env.master_addr, co));
  } catch (const std::exception& e) {
    const std::string msg = first_line(e.what());
    if (so.isServer)
      throw DistError("rank 0 could not open the rendezvous store on " + where +
                      " (is MASTER_PORT " + std::to_string(env.master_port) +
                      " in use by another run? pick another with --master-port or MASTER_PORT): " + msg);
    throw DistError("rank " + std::to_string(env.rank) + " could not reach the rendezvous store of rank 0 at " + where +
                    " within " + seconds(options.timeout) + " (check MASTER_ADDR / MASTER_PORT and that rank 0 runs): " +
                    msg);
  }

  // Join: count ranks in, then wait for the world to fill.
  try {
    m.store->add("joined", 1);
    const auto deadline = Clock::now() + options.timeout;
    int64_t joined = 0;
    while ((joined = m.store->add("joined", 0)) < env.world_size) {
      if (Clock::now() > deadline)
        throw DistError("only " + std::to_string(joined) + " of " + std::to_string(env.world_size) +
                        " ranks joined the run at " + where + " within " + seconds(options.timeout) +
                        " (WORLD_SIZE = " + std::to_string(env.world_size) + "; are all ranks started?)");
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
  } catch (const DistError&) {
    throw;
  } catch (const std::exception& e) {
    throw DistError("rank " + std::to_string(env.rank) + " lost the rendezvous store at " + where +
                    " while joining: " + first_line(e.what()));
  }

  // Heartbeat.
  m.beat = std::thread([&m, key = "beat/" + std::to_string(env.rank)] {
    std::unique_lock<std::mutex> lock(m.mu);
    while (!m.stop) {
      try {
        m.beat_store->add(key, 1);
      } catch (...) {
        return;  // the store is gone: the run is ending or failing; the main thread reports it
      }
      m.cv.wait_for(lock, kBeat, [&m] { return m.stop; });
    }
  });

  try {
    if (g->backend_ == "gloo") {
      auto o = c10d::ProcessGroupGloo::Options::create(options.timeout);
      if (const char* ifname = std::getenv("GLOO_SOCKET_IFNAME"))
        o->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
      else if (env.world_size == env.local_world_size && loopback(env.master_addr))
        o->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
      else
        o->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
      o->threads = 2;
      m.gloo = c10::make_intrusive<c10d::ProcessGroupGloo>(
          c10::make_intrusive<c10d::PrefixStore>("gloo/", m.store), env.rank, env.world_size, o);
    } else {
#ifdef RAFARE_WITH_NCCL
      auto o = c10d::ProcessGroupNCCL::Options::create();
      o->timeout = options.timeout;
      m.nccl = c10::make_intrusive<c10d::ProcessGroupNCCL>(c10::make_intrusive<c10d::PrefixStore>("nccl/", m.store),
                                                           env.rank, env.world_size, o);
#endif
    }
  } catch (const std::exception& e) {
    g->fail("building the " + g->backend_ + " process group", e);
  }
  g->connected_ = true;
  return g;
}

DistGroup::~DistGroup() {
  try {
    finish();
  } catch (...) {
  }
  impl_->stop_heartbeat();
}

void DistGroup::fail(const std::string& what, const std::exception& e) {
  const std::string cause = first_line(e.what());
  // Which ranks stopped beating? Two readings of every counter, 4 beats apart.
  std::vector<int> lost;
  bool store_gone = false;
  try {
    std::vector<int64_t> before(static_cast<size_t>(env_.world_size));
    for (int r = 0; r < env_.world_size; ++r) before[r] = impl_->store->add("beat/" + std::to_string(r), 0);
    std::this_thread::sleep_for(4 * kBeat);
    for (int r = 0; r < env_.world_size; ++r)
      if (r != env_.rank && impl_->store->add("beat/" + std::to_string(r), 0) == before[r]) lost.push_back(r);
  } catch (const std::exception&) {
    store_gone = true;
  }
  std::ostringstream msg;
  const std::string me = "rank " + std::to_string(env_.rank) + " of " + std::to_string(env_.world_size);
  if (store_gone) {
    msg << me << ": " << (impl_->hosts_store ? "the rendezvous store" : "rank 0 (the host of the rendezvous store)")
        << " is lost during " << what << ": " << cause;
  } else if (!lost.empty()) {
    msg << (lost.size() == 1 ? "rank " : "ranks ");
    for (size_t i = 0; i < lost.size(); ++i) msg << (i ? ", " : "") << lost[i];
    msg << " of " << env_.world_size << (lost.size() == 1 ? " is" : " are") << " lost (no heartbeat for "
        << seconds(4 * kBeat) << ") during " << what << " (seen by rank " << env_.rank << "): " << cause;
  } else {
    msg << me << ": " << what << " failed while every rank's heartbeat goes on (a rank is stalled or "
        << "failed on its own; see its log): " << cause;
  }
  throw DistError(msg.str());
}

void DistGroup::broadcast(const std::vector<at::Tensor>& tensors, const std::string& what) {
  try {
    for (const at::Tensor& t : tensors) {
      std::vector<at::Tensor> one{t.is_contiguous() ? t : t.contiguous()};
      c10d::BroadcastOptions o;
      o.rootRank = 0;
      impl_->run([&](auto& pg) { pg.broadcast(one, o)->wait(); });
      if (!t.is_contiguous()) t.copy_(one[0]);
    }
  } catch (const DistError&) {
    throw;
  } catch (const std::exception& e) {
    fail(what, e);
  }
}

void DistGroup::allreduce_mean(const std::vector<at::Tensor>& tensors, const std::string& what) {
  try {
    // Buckets of one dtype and device, in order.
    size_t i = 0;
    while (i < tensors.size()) {
      std::vector<at::Tensor> bucket{tensors[i]};
      int64_t size = tensors[i].numel() * static_cast<int64_t>(tensors[i].element_size());
      size_t j = i + 1;
      for (; j < tensors.size() && size < options_.bucket_bytes; ++j) {
        if (tensors[j].scalar_type() != tensors[i].scalar_type() || tensors[j].device() != tensors[i].device()) break;
        bucket.push_back(tensors[j]);
        size += tensors[j].numel() * static_cast<int64_t>(tensors[j].element_size());
      }
      std::vector<at::Tensor> flat;
      if (bucket.size() == 1 && bucket[0].is_contiguous()) {
        flat.push_back(bucket[0]);
      } else {
        std::vector<at::Tensor> views;
        for (const at::Tensor& t : bucket) views.push_back(t.reshape({-1}));
        flat.push_back(at::cat(views));
      }
      impl_->run([&](auto& pg) { pg.allreduce(flat)->wait(); });
      flat[0].div_(env_.world_size);
      if (!(bucket.size() == 1 && bucket[0].is_contiguous())) {
        int64_t off = 0;
        for (const at::Tensor& t : bucket) {
          t.copy_(flat[0].slice(0, off, off + t.numel()).view(t.sizes()));
          off += t.numel();
        }
      }
      i = j;
    }
  } catch (const DistError&) {
    throw;
  } catch (const std::exception& e) {
    fail(what, e);
  }
}

std::vector<double> DistGroup::allreduce_values(const std::vector<double>& values, bool mean,
                                                const std::string& what) {
  if (values.empty()) return {};
  at::Tensor t = at::tensor(values, at::TensorOptions().dtype(at::kDouble)).to(impl_->device);
  try {
    std::vector<at::Tensor> one{t};
    impl_->run([&](auto& pg) { pg.allreduce(one)->wait(); });
  } catch (const std::exception& e) {
    fail(what, e);
  }
  if (mean) t.div_(env_.world_size);
  t = t.to(at::kCPU).contiguous();
  return {t.data_ptr<double>(), t.data_ptr<double>() + t.numel()};
}

std::vector<double> DistGroup::allreduce_mean(const std::vector<double>& values, const std::string& what) {
  return allreduce_values(values, true, what);
}

std::vector<double> DistGroup::allreduce_sum(const std::vector<double>& values, const std::string& what) {
  return allreduce_values(values, false, what);
}

void DistGroup::barrier(const std::string& what) {
  // A one-element allreduce: Gloo's barrier and NCCL's need no device guesswork.
  allreduce_values({0.0}, false, what);
}

void DistGroup::wait_for_rank0(const std::string& tag, const std::string& what) {
  const std::string key = "sync/" + tag;
  try {
    if (env_.rank == 0) {
      impl_->store->set(key, bytes("1"));
      return;
    }
    int64_t beat = impl_->store->add("beat/0", 0);
    auto last_change = Clock::now();
    while (!impl_->store->check({key})) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      const int64_t now = impl_->store->add("beat/0", 0);
      if (now != beat) {
        beat = now;
        last_change = Clock::now();
      } else if (Clock::now() - last_change > options_.timeout) {
        throw DistError("rank 0 of " + std::to_string(env_.world_size) + " is lost (no heartbeat for " +
                        seconds(options_.timeout) + ") while rank " + std::to_string(env_.rank) + " waited for " +
                        what);
      }
    }
  } catch (const DistError&) {
    throw;
  } catch (const std::exception& e) {
    throw DistError("rank " + std::to_string(env_.rank) + " of " + std::to_string(env_.world_size) + ": rank 0 " +
                    "(the host of the rendezvous store) is lost while waiting for " + what + ": " +
                    first_line(e.what()));
  }
}

void DistGroup::check_same(const std::map<std::string, std::string>& fields, const std::string& what) {
  std::string mine;
  for (const auto& [k, v] : fields) mine += k + "\n" + v + "\n";
  std::vector<std::string> all(static_cast<size_t>(env_.world_size));
  try {
    impl_->store->set("check/" + what + "/" + std::to_string(env_.rank), bytes(mine));
    for (int r = 0; r < env_.world_size; ++r) all[r] = text(impl_->store->get("check/" + what + "/" + std::to_string(r)));
  } catch (const std::exception& e) {
    fail("the start-up check of " + what, e);
  }
  auto parse = [](const std::string& s) {
    std::map<std::string, std::string> m;
    std::istringstream in(s);
    std::string k, v;
    while (std::getline(in, k) && std::getline(in, v)) m[k] = v;
    return m;
  };
  const auto ref = parse(all[0]);
  for (int r = 1; r < env_.world_size; ++r) {
    const auto other = parse(all[r]);
    for (const auto& [k, v] : ref) {
      auto it = other.find(k);
      const std::string theirs = it == other.end() ? "(none)" : it->second;
      if (theirs != v)
        throw DistError("rank " + std::to_string(r) + " differs from rank 0 in its " + k + ": '" + theirs +
                        "' against rank 0's '" + v + "' (" + what + "; every rank must run the same code, config " +
                        "and dataset)");
    }
  }
}

void DistGroup::finish() {
  if (finished_ || !connected_) return;
  finished_ = true;
  barrier("the end of the run");
  impl_->stop_heartbeat();
  try {
    impl_->store->add("done", 1);
    if (impl_->hosts_store) {
      // Keep serving the store until every rank is through with it.
      const auto deadline = Clock::now() + options_.timeout;
      while (impl_->store->add("done", 0) < env_.world_size && Clock::now() < deadline)
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  } catch (const std::exception&) {
    // The host may already be gone after the barrier; nothing is left to do.
  }
}

}  // namespace rafare::dist
