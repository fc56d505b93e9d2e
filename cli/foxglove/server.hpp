#pragma once
// A Foxglove WebSocket server (protocol `foxglove.websocket.v1`, foxglove/ws-protocol
// docs/spec.md) on WebSocket++ and standalone Asio. It knows no DDS: the caller adds channels and
// publishes serialized messages; the server advertises them, keeps each client's subscriptions
// and sends what a client subscribed to.
//
//   fovea::foxglove::Server server({.port = 8765, .name = "fovea bridge"});
//   auto id = server.add_channel({.topic = "head/joint_state", .schema_name =
//   "fovea::msg::JointState",
//                                 .schema = idl_text});
//   server.set_subscription_handler([](ChannelId c, bool active) { /* open or close a reader */ });
//   server.publish(id, received_ns, cdr_bytes);  // any thread, never waits for a socket
//
// Every client has a bounded send queue: when a slow or stalled client has more than
// `max_queued_bytes` waiting, its oldest queued messages are dropped (counted per client, logged
// and reported to it by a status message), so one client never holds up the publisher or the
// others. The server runs on one thread of its own.
//
// This header is also read as C++17: WebSocket++ 0.8.2 (Debian 12) does not compile as C++20
// (template-id constructors), so server.cpp is built as C++17 and its interface avoids C++20.

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#if __cplusplus >= 202002L
#include <span>
#endif
#include <string>
#include <vector>

namespace fovea::foxglove {

using ChannelId = std::uint32_t;

/// What a channel's Advertise says.
struct ChannelSpec {
  std::string topic;
  std::string encoding = "cdr";
  std::string schema_name;
  std::string schema_encoding = "omgidl";
  std::string schema;  ///< schema text (self-contained OMG IDL for `omgidl`)
};

struct ServerOptions {
  std::string host = "0.0.0.0";
  std::uint16_t port = 8765;  ///< 0: any free port (see Server::port())
  std::string name = "fovea";
  std::map<std::string, std::string> metadata;  ///< sent in serverInfo
  /// Bytes a client may have waiting before its oldest messages are dropped.
  std::size_t max_queued_bytes = 32u << 20;
  /// Log lines (connects, disconnects, drops) go here; empty: stderr.
  std::function<void(const std::string&)> log;
};

/// Counters of one connected client.
struct ClientStats {
  std::string remote;  ///< "host:port" of the client
  std::size_t subscriptions = 0;
  std::uint64_t sent = 0;     ///< messages handed to the socket
  std::uint64_t dropped = 0;  ///< messages dropped because the client fell behind
  std::size_t queued_bytes = 0;
};

struct ServerStats {
  std::vector<ClientStats> clients;
  std::uint64_t published = 0;  ///< publish() calls that had at least one subscriber
  std::uint64_t dropped = 0;    ///< messages dropped for all clients, including gone ones
};

class Server {
 public:
  /// Listens at once; throws std::runtime_error naming the address when it cannot.
  explicit Server(ServerOptions options);
  ~Server();  ///< closes every connection and joins the server thread
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  /// The port listened on (the one chosen when options.port was 0).
  std::uint16_t port() const;

  /// Advertises a channel to every client, now and to those that connect later.
  ChannelId add_channel(const ChannelSpec& spec);
  /// Unadvertises it; clients' subscriptions of it end. The subscription handler is not called.
  void remove_channel(ChannelId channel);

  /// Sends `payload` to every client subscribed to `channel`, stamped `receive_ns`. Copies the
  /// bytes and returns without waiting for any socket; a no-op for an unknown channel or one
  /// nobody subscribed to.
  void publish(ChannelId channel, std::uint64_t receive_ns, const std::uint8_t* payload,
               std::size_t size);
#if __cplusplus >= 202002L
  void publish(ChannelId channel, std::uint64_t receive_ns, std::span<const std::uint8_t> payload) {
    publish(channel, receive_ns, payload.data(), payload.size());
  }
#endif
  /// True when some client subscribes to `channel`.
  bool has_subscribers(ChannelId channel) const;

  /// Called on the server thread when a channel gets its first subscriber (true) or loses its
  /// last (false, also when the last subscriber disconnects). Never called with a lock held that
  /// publish() takes, so the handler may close whatever calls publish().
  void set_subscription_handler(std::function<void(ChannelId, bool active)> handler);

  ServerStats stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The Message Data frame of the protocol: opcode 0x01, subscription id, receive timestamp (both
/// little endian), payload.
std::string message_data_frame(std::uint32_t subscription_id, std::uint64_t receive_ns,
                               const std::uint8_t* payload, std::size_t size);

}  // namespace fovea::foxglove
