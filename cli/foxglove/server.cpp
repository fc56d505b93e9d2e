#include "foxglove/server.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <iostream>
#include <mutex>
#include <stdexcept>
#include <thread>

#include <nlohmann/json.hpp>
#include <websocketpp/config/asio_no_tls.hpp>
#include <websocketpp/server.hpp>

namespace fovea::foxglove {
namespace {

using WsServer = websocketpp::server<websocketpp::config::asio>;
using websocketpp::connection_hdl;
using json = nlohmann::json;

constexpr const char* kSubprotocol = "foxglove.websocket.v1";
// WebSocket++ holds at most this much of a client's data at a time; the rest waits in the
// client's own queue, where it can still be dropped when the client falls behind.
constexpr std::size_t kSocketLowWaterBytes = 1u << 20;
constexpr auto kStalledPoll = std::chrono::milliseconds(2);
constexpr auto kDropReportInterval = std::chrono::seconds(1);

enum class Level { info = 0, warning = 1, error = 2 };

struct Frame {
  std::shared_ptr<const std::string> bytes;
  bool binary = false;
};

struct Client {
  connection_hdl hdl;
  std::string remote;
  std::unique_ptr<asio::steady_timer> timer;  // server thread only
  // Guarded by Impl::mutex_.
  std::map<std::uint32_t, ChannelId> subscriptions;  // subscription id -> channel
  // Guarded by queue_mutex.
  std::mutex queue_mutex;
  std::deque<Frame> queue;
  std::size_t queue_bytes = 0;
  bool flush_posted = false;
  bool closed = false;
  std::uint64_t sent = 0;
  std::uint64_t dropped = 0;
  // Server thread only.
  std::uint64_t dropped_reported = 0;
  std::chrono::steady_clock::time_point last_drop_report{};
  // Written by the server thread, read by publishers: what WebSocket++ still holds.
  std::atomic<std::size_t> socket_bytes{0};
};

struct Subscriber {
  std::shared_ptr<Client> client;
  std::uint32_t subscription_id;
};

struct Channel {
  ChannelSpec spec;
  std::vector<Subscriber> subscribers;
};

json advertise_entry(ChannelId id, const ChannelSpec& spec) {
  return {{"id", id},
          {"topic", spec.topic},
          {"encoding", spec.encoding},
          {"schemaName", spec.schema_name},
          {"schema", spec.schema},
          {"schemaEncoding", spec.schema_encoding}};
}

std::string status_text(Level level, const std::string& message) {
  return json{{"op", "status"}, {"level", static_cast<int>(level)}, {"message", message}}.dump();
}

}  // namespace

std::string message_data_frame(std::uint32_t subscription_id, std::uint64_t receive_ns,
                               const std::uint8_t* payload, std::size_t size) {
  std::string frame(1 + 4 + 8 + size, '\0');
  auto* p = reinterpret_cast<std::uint8_t*>(frame.data());
  p[0] = 0x01;
  for (int i = 0; i < 4; ++i) p[1 + i] = static_cast<std::uint8_t>(subscription_id >> (8 * i));
  for (int i = 0; i < 8; ++i) p[5 + i] = static_cast<std::uint8_t>(receive_ns >> (8 * i));
  if (size > 0) std::memcpy(p + 13, payload, size);
  return frame;
}

struct Server::Impl {
  ServerOptions options;
  WsServer ws;
  std::thread thread;
  std::uint16_t port = 0;
  std::string session_id;

  mutable std::mutex mutex_;  // channels, clients, subscriptions, handler
  std::map<ChannelId, Channel> channels;
  std::map<connection_hdl, std::shared_ptr<Client>, std::owner_less<connection_hdl>> clients;
  ChannelId next_channel = 1;
  std::function<void(ChannelId, bool)> handler;
  std::atomic<std::uint64_t> published{0};
  std::atomic<std::uint64_t> dropped_total{0};

  std::mutex done_mutex;
  std::condition_variable done_cv;
  bool done = false;

  void log(const std::string& line) const {
    if (options.log) {
      options.log(line);
    } else {
      std::cerr << "fovea bridge: " << line << "\n";
    }
  }

  // Queues a frame for a client and makes sure the server thread sends it. Binary frames are
  // dropped, oldest first, when the client already has max_queued_bytes waiting; text frames
  // (protocol control) are small and always kept.
  void enqueue(const std::shared_ptr<Client>& c, Frame frame) {
    const std::size_t size = frame.bytes->size();
    {
      std::lock_guard lock(c->queue_mutex);
      if (c->closed) return;
      if (frame.binary) {
        const std::size_t limit = options.max_queued_bytes;
        auto waiting = [&] { return c->queue_bytes + c->socket_bytes.load() + size; };
        for (auto it = c->queue.begin(); waiting() > limit && it != c->queue.end();) {
          if (it->binary) {
            c->queue_bytes -= it->bytes->size();
            it = c->queue.erase(it);
            ++c->dropped;
            dropped_total.fetch_add(1, std::memory_order_relaxed);
          } else {
            ++it;
          }
        }
        if (waiting() > limit) {
          ++c->dropped;
          dropped_total.fetch_add(1, std::memory_order_relaxed);
          return;
        }
      }
      c->queue_bytes += size;
      c->queue.push_back(std::move(frame));
      if (c->flush_posted) return;
      c->flush_posted = true;
    }
    asio::post(ws.get_io_service(), [this, c] { flush(c); });
  }

  void send_text(const std::shared_ptr<Client>& c, std::string text) {
    enqueue(c, {std::make_shared<const std::string>(std::move(text)), false});
  }

  // Server thread: hands queued frames to WebSocket++ while it holds little of this client's
  // data; when the socket is full (a stalled reader), looks again shortly.
  void flush(const std::shared_ptr<Client>& c) {
    websocketpp::lib::error_code ec;
    auto con = ws.get_con_from_hdl(c->hdl, ec);
    if (ec || con->get_state() != websocketpp::session::state::open) {
      std::lock_guard lock(c->queue_mutex);
      c->flush_posted = false;
      return;
    }
    report_drops(c);
    for (;;) {
      const std::size_t in_socket = con->get_buffered_amount();
      c->socket_bytes.store(in_socket);
      Frame frame;
      {
        std::lock_guard lock(c->queue_mutex);
        if (c->queue.empty()) {
          c->flush_posted = false;
          return;
        }
        if (in_socket >= kSocketLowWaterBytes) break;
        frame = std::move(c->queue.front());
        c->queue.pop_front();
        c->queue_bytes -= frame.bytes->size();
        ++c->sent;
      }
      ec = con->send(*frame.bytes, frame.binary ? websocketpp::frame::opcode::binary
                                                : websocketpp::frame::opcode::text);
      if (ec) {
        log("sending to " + c->remote + " failed: " + ec.message());
        std::lock_guard lock(c->queue_mutex);
        c->flush_posted = false;
        return;
      }
    }
    c->timer->expires_after(kStalledPoll);
    c->timer->async_wait([this, c](const asio::error_code& error) {
      if (!error) flush(c);
    });
  }

  void report_drops(const std::shared_ptr<Client>& c) {
    std::uint64_t dropped;
    {
      std::lock_guard lock(c->queue_mutex);
      dropped = c->dropped;
    }
    const auto now = std::chrono::steady_clock::now();
    if (dropped == c->dropped_reported || now - c->last_drop_report < kDropReportInterval) return;
    const std::string text = std::to_string(dropped - c->dropped_reported) + " messages dropped (" +
                             std::to_string(dropped) +
                             " in all): the client reads slower than its subscriptions arrive "
                             "(queue limit " +
                             std::to_string(options.max_queued_bytes) + " bytes)";
    c->dropped_reported = dropped;
    c->last_drop_report = now;
    log(c->remote + ": " + text);
    send_text(c, status_text(Level::warning, text));
  }

  void on_open(connection_hdl hdl) {
    auto c = std::make_shared<Client>();
    c->hdl = hdl;
    c->timer = std::make_unique<asio::steady_timer>(ws.get_io_service());
    websocketpp::lib::error_code ec;
    if (auto con = ws.get_con_from_hdl(hdl, ec); !ec) c->remote = con->get_remote_endpoint();
    json info = {{"op", "serverInfo"},
                 {"name", options.name},
                 {"capabilities", json::array()},
                 {"metadata", options.metadata},
                 {"sessionId", session_id}};
    json advertise = {{"op", "advertise"}, {"channels", json::array()}};
    {
      std::lock_guard lock(mutex_);
      clients[hdl] = c;
      for (const auto& [id, channel] : channels) {
        advertise["channels"].push_back(advertise_entry(id, channel.spec));
      }
    }
    log("client " + c->remote + " connected");
    send_text(c, info.dump());
    send_text(c, advertise.dump());
  }

  void on_close(connection_hdl hdl) {
    std::shared_ptr<Client> c;
    std::vector<ChannelId> inactive;
    std::function<void(ChannelId, bool)> h;
    {
      std::lock_guard lock(mutex_);
      auto it = clients.find(hdl);
      if (it == clients.end()) return;
      c = it->second;
      clients.erase(it);
      for (const auto& [sub, channel_id] : c->subscriptions) {
        if (remove_subscriber(channel_id, c)) inactive.push_back(channel_id);
      }
      c->subscriptions.clear();
      h = handler;
    }
    std::uint64_t sent, dropped;
    {
      std::lock_guard lock(c->queue_mutex);
      c->closed = true;
      c->queue.clear();
      c->queue_bytes = 0;
      sent = c->sent;
      dropped = c->dropped;
    }
    c->timer->cancel();
    log("client " + c->remote + " disconnected (" + std::to_string(sent) + " messages sent, " +
        std::to_string(dropped) + " dropped)");
    if (h) {
      for (ChannelId id : inactive) h(id, false);
    }
  }

  // With mutex_ held. True when the channel has no subscriber left.
  bool remove_subscriber(ChannelId channel_id, const std::shared_ptr<Client>& c) {
    auto ch = channels.find(channel_id);
    if (ch == channels.end()) return false;
    auto& subs = ch->second.subscribers;
    const auto before = subs.size();
    subs.erase(std::remove_if(subs.begin(), subs.end(),
                              [&](const Subscriber& s) { return s.client == c; }),
               subs.end());
    return before > 0 && subs.empty();
  }

  void on_message(connection_hdl hdl, WsServer::message_ptr message) {
    std::shared_ptr<Client> c;
    {
      std::lock_guard lock(mutex_);
      auto it = clients.find(hdl);
      if (it == clients.end()) return;
      c = it->second;
    }
    if (message->get_opcode() != websocketpp::frame::opcode::text) {
      send_text(c, status_text(Level::error,
                               "binary client messages are not supported: this server does not "
                               "offer clientPublish or services"));
      return;
    }
    json request;
    try {
      request = json::parse(message->get_payload());
    } catch (const json::exception& e) {
      send_text(c, status_text(Level::error, std::string("message is not JSON: ") + e.what()));
      return;
    }
    const std::string op =
        request.is_object() && request.contains("op") && request["op"].is_string()
            ? request["op"].get<std::string>()
            : std::string();
    if (op == "subscribe") {
      subscribe(c, request);
    } else if (op == "unsubscribe") {
      unsubscribe(c, request);
    } else {
      send_text(c,
                status_text(Level::error, "unsupported op '" + op +
                                              "': this server handles subscribe and unsubscribe"));
    }
  }

  void subscribe(const std::shared_ptr<Client>& c, const json& request) {
    if (!request.contains("subscriptions") || !request["subscriptions"].is_array()) {
      send_text(c, status_text(Level::error,
                               "subscribe: 'subscriptions' must be an array of {id, channelId}"));
      return;
    }
    std::vector<std::string> problems;
    std::vector<ChannelId> activated;
    std::function<void(ChannelId, bool)> h;
    {
      std::lock_guard lock(mutex_);
      for (const auto& s : request["subscriptions"]) {
        if (!s.is_object() || !s.contains("id") || !s.contains("channelId") ||
            !s["id"].is_number_unsigned() || !s["channelId"].is_number_unsigned()) {
          problems.push_back("subscribe: entry " + s.dump() +
                             " is not {id, channelId} with non-negative integers");
          continue;
        }
        const auto sub = s["id"].get<std::uint32_t>();
        const auto channel_id = s["channelId"].get<ChannelId>();
        auto ch = channels.find(channel_id);
        if (ch == channels.end()) {
          problems.push_back("subscribe: channel " + std::to_string(channel_id) +
                             " is not advertised");
          continue;
        }
        if (c->subscriptions.count(sub)) {
          problems.push_back("subscribe: subscription id " + std::to_string(sub) +
                             " is already in use");
          continue;
        }
        auto& subs = ch->second.subscribers;
        if (std::any_of(subs.begin(), subs.end(),
                        [&](const Subscriber& x) { return x.client == c; })) {
          problems.push_back("subscribe: channel " + std::to_string(channel_id) + " (" +
                             ch->second.spec.topic + ") is already subscribed by this client");
          continue;
        }
        c->subscriptions[sub] = channel_id;
        subs.push_back({c, sub});
        if (subs.size() == 1) activated.push_back(channel_id);
      }
      h = handler;
    }
    for (const auto& p : problems) send_text(c, status_text(Level::warning, p));
    if (h) {
      for (ChannelId id : activated) h(id, true);
    }
  }

  void unsubscribe(const std::shared_ptr<Client>& c, const json& request) {
    if (!request.contains("subscriptionIds") || !request["subscriptionIds"].is_array()) {
      send_text(c, status_text(Level::error,
                               "unsubscribe: 'subscriptionIds' must be an array of numbers"));
      return;
    }
    std::vector<std::string> problems;
    std::vector<ChannelId> deactivated;
    std::function<void(ChannelId, bool)> h;
    {
      std::lock_guard lock(mutex_);
      for (const auto& s : request["subscriptionIds"]) {
        if (!s.is_number_unsigned()) {
          problems.push_back("unsubscribe: " + s.dump() + " is not a subscription id");
          continue;
        }
        const auto sub = s.get<std::uint32_t>();
        auto it = c->subscriptions.find(sub);
        if (it == c->subscriptions.end()) {
          problems.push_back("unsubscribe: no subscription " + std::to_string(sub));
          continue;
        }
        const ChannelId channel_id = it->second;
        c->subscriptions.erase(it);
        if (remove_subscriber(channel_id, c)) deactivated.push_back(channel_id);
      }
      h = handler;
    }
    for (const auto& p : problems) send_text(c, status_text(Level::warning, p));
    if (h) {
      for (ChannelId id : deactivated) h(id, false);
    }
  }

  std::vector<std::shared_ptr<Client>> all_clients() const {
    std::vector<std::shared_ptr<Client>> out;
    std::lock_guard lock(mutex_);
    for (const auto& [hdl, c] : clients) out.push_back(c);
    return out;
  }
};

Server::Server(ServerOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
  Impl& m = *impl_;
  m.session_id = std::to_string(std::chrono::duration_cast<std::chrono::nanoseconds>(
                                    std::chrono::system_clock::now().time_since_epoch())
                                    .count());
  m.ws.clear_access_channels(websocketpp::log::alevel::all);
  m.ws.clear_error_channels(websocketpp::log::elevel::all);
  m.ws.init_asio();
  m.ws.set_reuse_addr(true);
  m.ws.set_validate_handler([&m](connection_hdl hdl) {
    auto con = m.ws.get_con_from_hdl(hdl);
    for (const auto& p : con->get_requested_subprotocols()) {
      if (p == kSubprotocol) {
        con->select_subprotocol(kSubprotocol);
        return true;
      }
    }
    m.log("refused a connection from " + con->get_remote_endpoint() +
          ": it did not offer the subprotocol " + kSubprotocol);
    con->set_status(websocketpp::http::status_code::bad_request);
    return false;
  });
  m.ws.set_open_handler([&m](connection_hdl hdl) { m.on_open(hdl); });
  m.ws.set_close_handler([&m](connection_hdl hdl) { m.on_close(hdl); });
  m.ws.set_fail_handler([&m](connection_hdl hdl) { m.on_close(hdl); });
  m.ws.set_message_handler(
      [&m](connection_hdl hdl, WsServer::message_ptr msg) { m.on_message(hdl, msg); });
  const std::string where = m.options.host + ":" + std::to_string(m.options.port);
  try {
    asio::ip::tcp::endpoint endpoint(asio::ip::make_address(m.options.host), m.options.port);
    m.ws.listen(endpoint);
    m.ws.start_accept();
    asio::error_code ec;
    m.port = m.ws.get_local_endpoint(ec).port();
    if (ec) throw std::runtime_error(ec.message());
  } catch (const std::exception& e) {
    throw std::runtime_error("foxglove server: cannot listen on " + where + ": " + e.what());
  }
  m.thread = std::thread([&m] {
    try {
      m.ws.run();
    } catch (const std::exception& e) {
      m.log(std::string("server thread stopped: ") + e.what());
    }
    std::lock_guard lock(m.done_mutex);
    m.done = true;
    m.done_cv.notify_all();
  });
}

Server::~Server() {
  Impl& m = *impl_;
  asio::post(m.ws.get_io_service(), [&m] {
    websocketpp::lib::error_code ec;
    m.ws.stop_listening(ec);
    for (const auto& c : m.all_clients()) {
      c->timer->cancel();
      m.ws.close(c->hdl, websocketpp::close::status::going_away, "server shutting down", ec);
    }
  });
  {
    // A stalled client never answers the close handshake; do not wait for its timeout.
    std::unique_lock lock(m.done_mutex);
    m.done_cv.wait_for(lock, std::chrono::seconds(1), [&m] { return m.done; });
  }
  m.ws.stop();
  m.thread.join();
}

std::uint16_t Server::port() const { return impl_->port; }

ChannelId Server::add_channel(const ChannelSpec& spec) {
  Impl& m = *impl_;
  ChannelId id;
  std::vector<std::shared_ptr<Client>> targets;
  {
    std::lock_guard lock(m.mutex_);
    id = m.next_channel++;
    m.channels[id] = Channel{spec, {}};
    for (const auto& [hdl, c] : m.clients) targets.push_back(c);
  }
  const std::string text =
      json{{"op", "advertise"}, {"channels", json::array({advertise_entry(id, spec)})}}.dump();
  for (const auto& c : targets) m.send_text(c, text);
  return id;
}

void Server::remove_channel(ChannelId channel) {
  Impl& m = *impl_;
  std::vector<std::shared_ptr<Client>> targets;
  {
    std::lock_guard lock(m.mutex_);
    auto ch = m.channels.find(channel);
    if (ch == m.channels.end()) return;
    for (const auto& s : ch->second.subscribers) s.client->subscriptions.erase(s.subscription_id);
    m.channels.erase(ch);
    for (const auto& [hdl, c] : m.clients) targets.push_back(c);
  }
  const std::string text =
      json{{"op", "unadvertise"}, {"channelIds", json::array({channel})}}.dump();
  for (const auto& c : targets) m.send_text(c, text);
}

void Server::publish(ChannelId channel, std::uint64_t receive_ns, const std::uint8_t* payload,
                     std::size_t size) {
  Impl& m = *impl_;
  std::vector<Subscriber> targets;
  {
    std::lock_guard lock(m.mutex_);
    auto ch = m.channels.find(channel);
    if (ch == m.channels.end() || ch->second.subscribers.empty()) return;
    targets = ch->second.subscribers;
  }
  m.published.fetch_add(1, std::memory_order_relaxed);
  for (const auto& s : targets) {
    m.enqueue(s.client, {std::make_shared<const std::string>(
                             message_data_frame(s.subscription_id, receive_ns, payload, size)),
                         true});
  }
}

bool Server::has_subscribers(ChannelId channel) const {
  std::lock_guard lock(impl_->mutex_);
  auto ch = impl_->channels.find(channel);
  return ch != impl_->channels.end() && !ch->second.subscribers.empty();
}

void Server::set_subscription_handler(std::function<void(ChannelId, bool)> handler) {
  std::lock_guard lock(impl_->mutex_);
  impl_->handler = std::move(handler);
}

ServerStats Server::stats() const {
  ServerStats out;
  out.published = impl_->published.load();
  out.dropped = impl_->dropped_total.load();
  for (const auto& c : impl_->all_clients()) {
    ClientStats s;
    s.remote = c->remote;
    {
      std::lock_guard lock(impl_->mutex_);
      s.subscriptions = c->subscriptions.size();
    }
    std::lock_guard lock(c->queue_mutex);
    s.sent = c->sent;
    s.dropped = c->dropped;
    s.queued_bytes = c->queue_bytes + c->socket_bytes.load();
    out.clients.push_back(s);
  }
  return out;
}

}  // namespace fovea::foxglove
