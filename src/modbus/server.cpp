#include "modbus/server.hpp"
#include "sphered/log_limit.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <deque>
#include <list>
#include <mutex>

#include "sphered/error.hpp"
#include "sphered/frame.hpp"
#include "sphered/unique_fd.hpp"
#include "modbus/mbap.hpp"
#include "modbus/plc_state.hpp"

namespace sphered {

using modbus::SteadyTime;
using std::chrono::milliseconds;
using Clock = std::chrono::steady_clock;

namespace {

// Room for a few pipelined requests; when full we stop reading (backpressure).
constexpr std::size_t kInputCapacity = 4 * modbus::kMaxFrameSize;
// Results queued between the measurement thread and the poll thread; the poll
// thread drains it every loop, so this bound only matters if it is stuck.
constexpr std::size_t kMaxInbox = 4096;
constexpr milliseconds kMaxPollWait{250};
// A connection idle this long may be evicted for a new client when every
// slot is taken (README, "Robustness and security").
constexpr milliseconds kEvictIdle{1000};

std::string peer_to_string(const sockaddr_storage& ss) {
  char host[INET6_ADDRSTRLEN] = "?";
  unsigned port = 0;
  if (ss.ss_family == AF_INET) {
    const auto* a = reinterpret_cast<const sockaddr_in*>(&ss);
    inet_ntop(AF_INET, &a->sin_addr, host, sizeof host);
    port = ntohs(a->sin_port);
    return std::string(host) + ":" + std::to_string(port);
  }
  if (ss.ss_family == AF_INET6) {
    const auto* a = reinterpret_cast<const sockaddr_in6*>(&ss);
    inet_ntop(AF_INET6, &a->sin6_addr, host, sizeof host);
    port = ntohs(a->sin6_port);
  }
  return "[" + std::string(host) + "]:" + std::to_string(port);
}

// Refused connections are logged, but a scanner must not flood the journal.
class LogThrottle {
 public:
  bool allow(SteadyTime now) {
    if (now - window_ >= std::chrono::seconds(1)) {
      if (suppressed_) spdlog::warn("modbus: {} more refused connections not logged", suppressed_);
      window_ = now, count_ = 0, suppressed_ = 0;
    }
    if (++count_ <= 10) return true;
    ++suppressed_;
    return false;
  }

 private:
  SteadyTime window_{};
  int count_ = 0;
  std::uint64_t suppressed_ = 0;
};

}  // namespace

// Shared with the ResultStore listener, which may outlive the server.
struct ResultInbox {
  std::mutex mu;
  bool closed = false;
  UniqueFd wake_fd;  // eventfd: the listener's writes wake the poll loop
  std::deque<modbus::ResultEvent> events;
  std::uint64_t dropped = 0;
};

struct Connection {
  UniqueFd fd;  // closed by close_conn() (or when the connection is dropped)
  std::string peer;
  sockaddr_storage addr{};  // for re-checking the allow lists after a reload
  modbus::RequestPolicy policy;
  std::array<std::uint8_t, kInputCapacity> in{};
  std::size_t in_len = 0;
  std::vector<std::uint8_t> out;
  std::size_t out_off = 0;
  SteadyTime last_request{};
  SteadyTime partial_since{};
  bool partial = false;
  double tokens = 1;
  SteadyTime tokens_at{};
  bool dead = false;
  bool eof = false;  // the peer half-closed: answer what it sent, then close
};

struct ModbusServer::Impl {
  Impl(const ModbusConfig& c, ResultStore& r, StatusBoard& s, MeasurementControl& m)
      : cfg(c),
        results(r),
        status(s),
        control(m),
        gate(std::make_shared<modbus::TriggerGate>(m)),
        inbox(std::make_shared<ResultInbox>()) {}

  ModbusConfig cfg;
  ResultStore& results;
  StatusBoard& status;
  MeasurementControl& control;
  std::shared_ptr<modbus::TriggerGate> gate;
  std::shared_ptr<ResultInbox> inbox;
  std::unique_ptr<modbus::PlcStateMachine> sm;
  modbus::PoseRecorder recorder;
  UniqueFd listen_fd;
  std::thread thread;
  std::atomic<bool> stop{false};
  bool started = false;
  std::list<Connection> conns;
  LogThrottle refuse_log;
  // A PLC that reconnects for every poll must not flood the journal: at most
  // 5 connect and 5 close lines per 10 s, the rest counted.
  LogLimiter conn_log;
  double bucket_size = 1;

  mutable std::mutex stats_mu;
  ModbusServerStats st;

  std::mutex access_mu;  // guards pending_access (set_access() from another thread)
  std::optional<std::pair<std::vector<IpNetwork>, std::optional<std::vector<IpNetwork>>>> pending_access;
  void apply_access();

  void bump(std::uint64_t ModbusServerStats::*f, std::uint64_t n = 1) {
    std::lock_guard lk(stats_mu);
    st.*f += n;
  }

  void run();
  void accept_all(SteadyTime now);
  void read_from(Connection& c);
  void process(Connection& c, SteadyTime now);
  void flush(Connection& c);
  void close_conn(Connection& c, const char* why);
  void reap_closed_peers();
  static bool has_complete_frame(const Connection& c);
  // Connections still open (closed ones stay in `conns`, marked dead, until
  // run() drops them: the poll loop may hold pointers to them).
  std::size_t live_connections() const {
    return static_cast<std::size_t>(
        std::count_if(conns.begin(), conns.end(), [](const Connection& c) { return !c.dead; }));
  }
  void drain_inbox();
};

ModbusServer::ModbusServer(const ModbusConfig& config, ResultStore& results, StatusBoard& status,
                           MeasurementControl& control)
    : impl_(std::make_unique<Impl>(config, results, status, control)) {}

ModbusServer::~ModbusServer() {
  stop();
  std::lock_guard lk(impl_->inbox->mu);
  impl_->inbox->closed = true;
  impl_->inbox->wake_fd.reset();
}

void ModbusServer::start() {
  Impl& d = *impl_;
  if (d.started) throw StartupError("modbus: server already started");
  sockaddr_storage ss{};
  socklen_t len = 0;
  auto* a4 = reinterpret_cast<sockaddr_in*>(&ss);
  auto* a6 = reinterpret_cast<sockaddr_in6*>(&ss);
  if (inet_pton(AF_INET, d.cfg.listen.c_str(), &a4->sin_addr) == 1) {
    a4->sin_family = AF_INET;
    a4->sin_port = htons(static_cast<std::uint16_t>(d.cfg.port));
    len = sizeof(sockaddr_in);
  } else if (inet_pton(AF_INET6, d.cfg.listen.c_str(), &a6->sin6_addr) == 1) {
    a6->sin6_family = AF_INET6;
    a6->sin6_port = htons(static_cast<std::uint16_t>(d.cfg.port));
    len = sizeof(sockaddr_in6);
  } else {
    throw StartupError("modbus: listen address '" + d.cfg.listen + "' is not an IPv4 or IPv6 address");
  }
  if (d.cfg.port < 0 || d.cfg.port > 65535)
    throw StartupError("modbus: port " + std::to_string(d.cfg.port) + " out of range");
  const std::string where = d.cfg.listen + ":" + std::to_string(d.cfg.port);
  // Owned from here: every throw below closes it.
  UniqueFd fd(::socket(ss.ss_family, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
  if (!fd) throw StartupError("modbus: socket(): " + std::string(std::strerror(errno)));
  int one = 1, zero = 0;
  ::setsockopt(fd.get(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (ss.ss_family == AF_INET6) ::setsockopt(fd.get(), IPPROTO_IPV6, IPV6_V6ONLY, &zero, sizeof zero);
  if (::bind(fd.get(), reinterpret_cast<sockaddr*>(&ss), len) != 0 || ::listen(fd.get(), 16) != 0) {
    const int e = errno;
    throw StartupError("modbus: cannot listen on " + where + ": " + std::strerror(e));
  }
  sockaddr_storage bound{};
  socklen_t blen = sizeof bound;
  ::getsockname(fd.get(), reinterpret_cast<sockaddr*>(&bound), &blen);
  bound_port_ = ntohs(bound.ss_family == AF_INET ? reinterpret_cast<sockaddr_in*>(&bound)->sin_port
                                                 : reinterpret_cast<sockaddr_in6*>(&bound)->sin6_port);
  UniqueFd efd(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
  if (!efd) throw StartupError("modbus: eventfd(): " + std::string(std::strerror(errno)));
  d.listen_fd = std::move(fd);
  {
    std::lock_guard lk(d.inbox->mu);
    d.inbox->wake_fd = std::move(efd);
  }
  d.bucket_size = std::max(1.0, d.cfg.max_requests_per_s / 10.0);
  const SteadyTime now = Clock::now();
  d.sm = std::make_unique<modbus::PlcStateMachine>(d.cfg, d.status, d.control, *d.gate, now);
  if (d.recorder) d.sm->set_pose_recorder(d.recorder);
  if (auto r = d.results.latest()) d.sm->on_result({r, d.gate->observe()});

  // Runs on the measurement thread: queue and wake, nothing else.
  d.results.add_listener([inbox = d.inbox, gate = d.gate](const std::shared_ptr<const PublishedResult>& r) {
    std::lock_guard lk(inbox->mu);
    if (inbox->closed) return;
    if (inbox->events.size() >= kMaxInbox) {
      inbox->events.pop_front();
      ++inbox->dropped;
    }
    inbox->events.push_back({r, gate->observe()});
    const std::uint64_t one_event = 1;
    if (inbox->wake_fd) [[maybe_unused]]
      auto n = ::write(inbox->wake_fd.get(), &one_event, sizeof one_event);
  });
  d.started = true;
  d.thread = std::thread([&d] { d.run(); });
  spdlog::info("modbus: serving register map v{} on {} (port {}), max {} clients, float word order {}",
               modbus::kMapVersion, d.cfg.listen, bound_port_.load(), d.cfg.max_clients,
               d.cfg.float_word_order == FloatWordOrder::abcd ? "ABCD" : "CDAB");
}

void ModbusServer::stop() {
  Impl& d = *impl_;
  if (!d.thread.joinable()) return;
  d.stop = true;
  {
    std::lock_guard lk(d.inbox->mu);
    d.inbox->closed = true;
    const std::uint64_t one = 1;
    if (d.inbox->wake_fd) [[maybe_unused]]
      auto n = ::write(d.inbox->wake_fd.get(), &one, sizeof one);
  }
  d.thread.join();
  d.conns.clear();  // closes every connection's socket
  d.listen_fd.reset();
  spdlog::info("modbus: server stopped");
}

void ModbusServer::set_pose_recorder(modbus::PoseRecorder r) { impl_->recorder = std::move(r); }

void ModbusServer::set_access(std::vector<IpNetwork> allow, std::optional<std::vector<IpNetwork>> write_allow) {
  std::lock_guard lk(impl_->access_mu);
  impl_->pending_access.emplace(std::move(allow), std::move(write_allow));
}

void ModbusServer::Impl::apply_access() {
  {
    std::lock_guard lk(access_mu);
    if (!pending_access) return;
    cfg.allow = std::move(pending_access->first);
    cfg.write_allow = std::move(pending_access->second);
    pending_access.reset();
  }
  int closed = 0, changed = 0;
  for (auto& c : conns) {
    if (c.dead) continue;
    const auto* sa = reinterpret_cast<const sockaddr*>(&c.addr);
    if (!network_list_allows(cfg.allow, sa)) {
      close_conn(c, "no longer in modbus.allow (configuration reloaded)");
      ++closed;
      continue;
    }
    const bool w = cfg.may_write(sa);
    if (w != c.policy.may_write) ++changed;
    c.policy.may_write = w;
  }
  spdlog::info(
      "modbus: access lists reloaded ({} allow, {} write_allow entries); {} connections closed, {} changed "
      "write permission",
      cfg.allow.size(), cfg.write_allow ? std::to_string(cfg.write_allow->size()) : std::string("= allow"), closed,
      changed);
}

ModbusServerStats ModbusServer::stats() const {
  std::lock_guard lk(impl_->stats_mu);
  return impl_->st;
}

void ModbusServer::Impl::drain_inbox() {
  std::deque<modbus::ResultEvent> events;
  std::uint64_t dropped = 0;
  {
    std::lock_guard lk(inbox->mu);
    events.swap(inbox->events);
    std::swap(dropped, inbox->dropped);
    if (inbox->wake_fd) {
      std::uint64_t v = 0;
      [[maybe_unused]] auto n = ::read(inbox->wake_fd.get(), &v, sizeof v);
    }
  }
  if (dropped) spdlog::warn("modbus: poll thread fell behind, {} results skipped", dropped);
  for (const auto& e : events) sm->on_result(e);
  if (!events.empty() || dropped) {
    const auto& c = sm->counters();
    std::lock_guard lk(stats_mu);
    st.results_seen = c.results_seen;
    st.results_dropped_overrun = c.results_dropped_overrun + dropped;
  }
}

bool ModbusServer::Impl::has_complete_frame(const Connection& c) {
  return c.in_len > 0 && modbus::scan_frame(std::span<const std::uint8_t>(c.in.data(), c.in_len)).status !=
                             modbus::ScanStatus::need_more;
}

// Before refusing a client for want of a slot: connections whose peer has
// closed or reset (not yet read by the poll loop) must not hold slots.
void ModbusServer::Impl::reap_closed_peers() {
  std::vector<pollfd> fds;
  std::vector<Connection*> cs;
  for (auto& c : conns)
    if (!c.dead) {
      fds.push_back({c.fd.get(), POLLIN, 0});
      cs.push_back(&c);
    }
  if (fds.empty() || ::poll(fds.data(), fds.size(), 0) <= 0) return;
  for (std::size_t i = 0; i < fds.size(); ++i) {
    Connection& c = *cs[i];
    if (fds[i].revents & (POLLERR | POLLHUP)) {
      close_conn(c, "peer gone");
    } else if (fds[i].revents & POLLIN) {
      read_from(c);
      if (!c.dead && c.eof && c.out.empty() && !has_complete_frame(c)) close_conn(c, "peer closed");
    }
  }
}

void ModbusServer::Impl::close_conn(Connection& c, const char* why) {
  if (c.dead) return;
  if (auto n = conn_log.admit("close")) spdlog::info("modbus: closing {}: {}{}", c.peer, why, LogLimiter::suffix(*n));
  c.fd.reset();
  c.dead = true;
}

void ModbusServer::Impl::accept_all(SteadyTime now) {
  for (;;) {
    sockaddr_storage ss{};
    socklen_t len = sizeof ss;
    // Owned at once: every `continue` below that refuses the client closes it.
    UniqueFd fd(::accept4(listen_fd.get(), reinterpret_cast<sockaddr*>(&ss), &len, SOCK_NONBLOCK | SOCK_CLOEXEC));
    if (!fd) {
      if (errno == EINTR || errno == ECONNABORTED) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) spdlog::warn("modbus: accept(): {}", std::strerror(errno));
      return;
    }
    const std::string peer = peer_to_string(ss);
    const auto* sa = reinterpret_cast<const sockaddr*>(&ss);
    // Counted before the close: a client that sees its connection refused
    // must also see it in the stats (the tests read them right after).
    if (!network_list_allows(cfg.allow, sa)) {
      bump(&ModbusServerStats::connections_refused);
      fd.reset();
      if (refuse_log.allow(now)) spdlog::warn("modbus: refused {}: not in modbus.allow", peer);
      continue;
    }
    if (live_connections() >= static_cast<std::size_t>(cfg.max_clients)) reap_closed_peers();
    if (live_connections() >= static_cast<std::size_t>(cfg.max_clients)) {
      // Full: the new client takes the slot of the connection idle longest,
      // if that one has been idle for kEvictIdle. A client polling faster
      // than that is never evicted; idle or slow holders cannot lock out a
      // PLC that reconnects.
      auto victim = conns.end();
      for (auto it = conns.begin(); it != conns.end(); ++it)
        if (!it->dead && (victim == conns.end() || it->last_request < victim->last_request)) victim = it;
      if (victim != conns.end() && now - victim->last_request >= kEvictIdle) {
        bump(&ModbusServerStats::connections_evicted);
        spdlog::warn("modbus: all {} slots taken: closing {} (idle {} ms) for {}", cfg.max_clients, victim->peer,
                     std::chrono::duration_cast<milliseconds>(now - victim->last_request).count(), peer);
        close_conn(*victim, "evicted: idle longest while all slots were taken");  // run() drops it
      }
    }
    if (live_connections() >= static_cast<std::size_t>(cfg.max_clients)) {
      bump(&ModbusServerStats::connections_refused);
      fd.reset();
      if (refuse_log.allow(now))
        spdlog::warn("modbus: refused {}: modbus.max_clients ({}) reached", peer, cfg.max_clients);
      continue;
    }
    int one = 1;
    ::setsockopt(fd.get(), IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    // Dead peers (cable pulled, host crashed: no FIN, no RST) are found by
    // TCP keepalive (idle 10 s, then 3 probes 5 s apart: gone within 25 s)
    // and by TCP_USER_TIMEOUT for unacknowledged replies (10 s); either way
    // the socket errors out and its slot is freed.
    int idle = 10, intvl = 5, cnt = 3;
    unsigned user_timeout_ms = 10000;
    ::setsockopt(fd.get(), SOL_SOCKET, SO_KEEPALIVE, &one, sizeof one);
    ::setsockopt(fd.get(), IPPROTO_TCP, TCP_KEEPIDLE, &idle, sizeof idle);
    ::setsockopt(fd.get(), IPPROTO_TCP, TCP_KEEPINTVL, &intvl, sizeof intvl);
    ::setsockopt(fd.get(), IPPROTO_TCP, TCP_KEEPCNT, &cnt, sizeof cnt);
    ::setsockopt(fd.get(), IPPROTO_TCP, TCP_USER_TIMEOUT, &user_timeout_ms, sizeof user_timeout_ms);
    Connection& c = conns.emplace_back();
    c.fd = std::move(fd);
    c.peer = peer;
    c.addr = ss;
    c.policy.may_write = cfg.may_write(sa);
    c.policy.unit_id = cfg.unit_id;
    c.last_request = c.tokens_at = now;
    c.tokens = bucket_size;
    bump(&ModbusServerStats::connections_accepted);
    if (auto n = conn_log.admit("connect"))
      spdlog::info("modbus: client {} connected{}{}", peer, c.policy.may_write ? "" : " (read-only)",
                   LogLimiter::suffix(*n));
  }
}

void ModbusServer::Impl::read_from(Connection& c) {
  while (c.in_len < c.in.size()) {
    const ssize_t n = ::recv(c.fd.get(), c.in.data() + c.in_len, c.in.size() - c.in_len, 0);
    if (n > 0) {
      c.in_len += static_cast<std::size_t>(n);
      continue;
    }
    if (n == 0) {
      // A half-close (shutdown(SHUT_WR) after the last request) still wants
      // its replies: run() closes once they have left.
      c.eof = true;
      return;
    }
    if (errno == EINTR) continue;
    if (errno != EAGAIN && errno != EWOULDBLOCK) close_conn(c, std::strerror(errno));
    return;
  }
}

void ModbusServer::Impl::flush(Connection& c) {
  while (!c.dead && c.out_off < c.out.size()) {
    const ssize_t n = ::send(c.fd.get(), c.out.data() + c.out_off, c.out.size() - c.out_off, MSG_NOSIGNAL);
    if (n > 0) {
      c.out_off += static_cast<std::size_t>(n);
    } else if (n < 0 && errno == EINTR) {
      continue;
    } else if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
      break;
    } else {
      close_conn(c, n < 0 ? std::strerror(errno) : "send failed");
      return;
    }
  }
  // At most one reply is ever pending: process() serves a connection's next
  // request only once its previous reply has left, so a client that does not
  // read is simply not served (and meets the idle timeout).
  if (c.out_off == c.out.size()) {
    c.out.clear();
    c.out_off = 0;
  }
}

void ModbusServer::Impl::process(Connection& c, SteadyTime now) {
  // Token bucket: refill, then handle complete frames while tokens last and
  // the previous replies have left (a client that does not read is not served).
  const double dt = std::chrono::duration<double>(now - c.tokens_at).count();
  c.tokens = std::min(bucket_size, c.tokens + dt * cfg.max_requests_per_s);
  c.tokens_at = now;
  std::size_t off = 0;
  while (!c.dead && c.out.empty() && c.tokens >= 1.0) {
    const auto scan = modbus::scan_frame(std::span<const std::uint8_t>(c.in.data() + off, c.in_len - off));
    if (scan.status == modbus::ScanStatus::need_more) break;
    if (scan.status != modbus::ScanStatus::frame) {
      bump(&ModbusServerStats::connections_closed_protocol);
      close_conn(c, scan.status == modbus::ScanStatus::bad_protocol ? "MBAP protocol id is not 0"
                                                                    : "MBAP length outside 2..254");
      return;
    }
    sm->tick(now);
    // scan_frame() guarantees an MBAP length >= 2: the unit id and the function code are there.
    const std::uint8_t function = c.in[off + modbus::kMbapHeaderSize];
    const auto res =
        modbus::handle_frame(std::span<const std::uint8_t>(c.in.data() + off, scan.size), *sm, c.policy, c.out);
    off += scan.size;
    c.tokens -= 1.0;
    c.last_request = now;
    if (res.close) {
      bump(&ModbusServerStats::connections_closed_protocol);
      close_conn(c, "PDU length does not match the MBAP length (possible smuggled request)");
      return;
    }
    {
      std::lock_guard lk(stats_mu);
      ++st.requests;
      ++st.requests_by_function[function];
      st.last_request_realtime_ns = now_realtime_ns();
      if (res.exception != modbus::ex::none) {
        ++st.exceptions;
        ++st.exceptions_by_function[{function, res.exception}];
      }
      if (res.write && res.exception == modbus::ex::illegal_function && !c.policy.may_write) ++st.writes_refused;
    }
    flush(c);
  }
  if (off > 0) {
    std::memmove(c.in.data(), c.in.data() + off, c.in_len - off);
    c.in_len -= off;
  }
  // A frame that has started but is not complete arms the partial-request timer.
  const bool head_partial =
      c.in_len > 0 &&
      modbus::scan_frame(std::span<const std::uint8_t>(c.in.data(), c.in_len)).status == modbus::ScanStatus::need_more;
  if (head_partial && !c.partial) c.partial_since = now;
  c.partial = head_partial;
}

void ModbusServer::Impl::run() {
  std::vector<pollfd> fds;
  std::vector<Connection*> polled;
  while (!stop.load()) {
    apply_access();
    SteadyTime now = Clock::now();
    sm->tick(now);  // first: results drained now are stamped with this time (result age)
    drain_inbox();

    SteadyTime wake = std::min(sm->next_deadline(), now + kMaxPollWait);
    for (auto& c : conns) {
      if (c.dead) continue;
      process(c, now);
      if (c.dead) continue;
      if (c.eof && c.out.empty() && !has_complete_frame(c)) {
        close_conn(c, "peer closed");
        continue;
      }
      if (c.partial && now - c.partial_since >= milliseconds(cfg.request_timeout_ms)) {
        bump(&ModbusServerStats::connections_closed_timeout);
        close_conn(c, "incomplete request timed out (modbus.request_timeout_ms)");
        continue;
      }
      if (cfg.idle_timeout_ms > 0 && now - c.last_request >= milliseconds(cfg.idle_timeout_ms)) {
        bump(&ModbusServerStats::connections_closed_timeout);
        close_conn(c, "idle (modbus.idle_timeout_ms)");
        continue;
      }
      if (c.partial) wake = std::min(wake, c.partial_since + milliseconds(cfg.request_timeout_ms));
      if (cfg.idle_timeout_ms > 0) wake = std::min(wake, c.last_request + milliseconds(cfg.idle_timeout_ms));
      if (c.tokens < 1.0 && c.in_len > 0) {
        const double wait_s = (1.0 - c.tokens) / cfg.max_requests_per_s;
        wake = std::min(wake, now + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(wait_s)));
      }
    }
    conns.remove_if([](const Connection& c) { return c.dead; });
    {
      std::lock_guard lk(stats_mu);
      st.clients_now = static_cast<std::uint32_t>(conns.size());
    }

    fds.clear();
    polled.clear();
    fds.push_back({listen_fd.get(), POLLIN, 0});
    {
      std::lock_guard lk(inbox->mu);
      fds.push_back({inbox->wake_fd.get(), POLLIN, 0});
    }
    for (auto& c : conns) {
      short ev = 0;
      if (c.in_len < c.in.size() && !c.eof) ev |= POLLIN;
      if (!c.out.empty()) ev |= POLLOUT;
      fds.push_back({c.fd.get(), ev, 0});
      polled.push_back(&c);
    }
    const auto wait_ms = std::chrono::ceil<milliseconds>(wake - Clock::now()).count();
    const int r =
        ::poll(fds.data(), fds.size(), static_cast<int>(std::clamp<long long>(wait_ms, 0, kMaxPollWait.count())));
    if (r < 0) {
      if (errno == EINTR) continue;
      spdlog::error("modbus: poll(): {}", std::strerror(errno));
      std::this_thread::sleep_for(milliseconds(10));
      continue;
    }
    now = Clock::now();
    if (fds[0].revents & POLLIN) accept_all(now);
    for (std::size_t i = 0; i < polled.size(); ++i) {
      Connection& c = *polled[i];
      const short re = fds[i + 2].revents;
      if (re & POLLOUT) flush(c);
      if (!c.dead && c.eof && (re & (POLLHUP | POLLERR)))
        close_conn(c, "peer gone");
      else if (!c.dead && (re & (POLLIN | POLLHUP | POLLERR)))
        read_from(c);
    }
  }
}

}  // namespace sphered
