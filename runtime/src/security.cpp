// DDS Security for a participant (dds.hpp apply_security): the credentials scripts/make-certs
// makes, checked with OpenSSL before Fast DDS reads them, so that a wrong file is reported by its
// name instead of a participant that Fast DDS refuses to create with a log line.
#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/pkcs7.h>
#include <openssl/x509.h>
#include <openssl/x509_vfy.h>

#include <fnmatch.h>

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>

#include <tinyxml2.h>

#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>

#include "dds.hpp"
#include "fovea/access.hpp"

namespace fovea::dds {
namespace {

namespace fs = std::filesystem;

template <class T, void (*Free)(T*)>
struct Deleter {
  void operator()(T* p) const { Free(p); }
};
using X509Ptr = std::unique_ptr<X509, Deleter<X509, X509_free>>;
using KeyPtr = std::unique_ptr<EVP_PKEY, Deleter<EVP_PKEY, EVP_PKEY_free>>;
using BioPtr = std::unique_ptr<BIO, Deleter<BIO, BIO_free_all>>;
using Pkcs7Ptr = std::unique_ptr<PKCS7, Deleter<PKCS7, PKCS7_free>>;
using StorePtr = std::unique_ptr<X509_STORE, Deleter<X509_STORE, X509_STORE_free>>;

const std::string kRemake = " (scripts/make-certs DIR --process NAME makes it)";

// The last OpenSSL error as text, and the queue emptied.
std::string openssl_error() {
  std::string text;
  while (const unsigned long e = ERR_get_error()) {
    char buf[256];
    ERR_error_string_n(e, buf, sizeof buf);
    text = buf;
  }
  return text.empty() ? "" : " (" + text + ")";
}

std::string read_file(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    throw std::runtime_error("DDS Security: '" + path + "' " +
                             (fs::exists(path, ec) ? "is not a file" : "does not exist") + kRemake);
  }
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  if (!in) throw std::runtime_error("DDS Security: cannot read '" + path + "'");
  return text.str();
}

BioPtr memory_bio(const std::string& text) {
  return BioPtr(BIO_new_mem_buf(text.data(), static_cast<int>(text.size())));
}

X509Ptr read_certificate(const std::string& path) {
  const std::string text = read_file(path);
  X509Ptr cert(PEM_read_bio_X509(memory_bio(text).get(), nullptr, nullptr, nullptr));
  if (!cert) {
    throw std::runtime_error("DDS Security: '" + path + "' is not a PEM X.509 certificate" +
                             openssl_error());
  }
  if (X509_cmp_current_time(X509_get0_notAfter(cert.get())) < 0) {
    throw std::runtime_error("DDS Security: the certificate '" + path + "' has expired");
  }
  if (X509_cmp_current_time(X509_get0_notBefore(cert.get())) > 0) {
    throw std::runtime_error("DDS Security: the certificate '" + path + "' is not valid yet");
  }
  return cert;
}

// An S/MIME document (governance, permissions) whose signature the permissions CA made; returns
// its content (the XML).
std::string read_signed(const std::string& path, X509* ca, const std::string& ca_path) {
  const std::string text = read_file(path);
  BIO* content = nullptr;
  Pkcs7Ptr p7(SMIME_read_PKCS7(memory_bio(text).get(), &content));
  BioPtr content_owner(content);
  if (!p7) {
    throw std::runtime_error("DDS Security: '" + path + "' is not an S/MIME signed document" +
                             openssl_error());
  }
  StorePtr store(X509_STORE_new());
  X509_STORE_add_cert(store.get(), ca);
  BioPtr out(BIO_new(BIO_s_mem()));
  if (PKCS7_verify(p7.get(), nullptr, store.get(), content, out.get(), PKCS7_TEXT) != 1) {
    throw std::runtime_error("DDS Security: '" + path + "' is not signed by the permissions CA '" +
                             ca_path + "'" + openssl_error());
  }
  char* data = nullptr;
  const long size = BIO_get_mem_data(out.get(), &data);
  return std::string(data, static_cast<std::size_t>(std::max(size, 0L)));
}

std::string file_uri(const std::string& path) {
  return "file://" + fs::absolute(path).lexically_normal().string();
}

// A distinguished name as its set of "type=value" parts, spaces around them dropped: the
// permissions' <subject_name> may be written "CN=head,O=fovea" or "O=fovea, CN=head".
std::vector<std::string> name_parts(const std::string& name) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  for (;;) {
    const std::size_t end = name.find_first_of(",/", start);
    std::string part =
        name.substr(start, end == std::string::npos ? std::string::npos : end - start);
    part.erase(0, part.find_first_not_of(' '));
    part.erase(part.find_last_not_of(' ') + 1);
    if (!part.empty()) parts.push_back(std::move(part));
    if (end == std::string::npos) break;
    start = end + 1;
  }
  std::sort(parts.begin(), parts.end());
  return parts;
}

std::string subject_of(X509* cert) {
  BioPtr out(BIO_new(BIO_s_mem()));
  X509_NAME_print_ex(out.get(), X509_get_subject_name(cert), 0, XN_FLAG_RFC2253);
  char* data = nullptr;
  const long size = BIO_get_mem_data(out.get(), &data);
  return std::string(data, static_cast<std::size_t>(std::max(size, 0L)));
}

std::string child_text(const tinyxml2::XMLElement* e, const char* name) {
  const auto* c = e == nullptr ? nullptr : e->FirstChildElement(name);
  const char* text = c == nullptr ? nullptr : c->GetText();
  std::string out = text == nullptr ? "" : text;
  out.erase(0, out.find_first_not_of(" \t\r\n"));
  out.erase(out.find_last_not_of(" \t\r\n") + 1);
  return out;
}

// DDS Security's dateTime (UTC, "2026-12-24T16:00:00"), as seconds since the epoch; -1 if not one.
long long utc_seconds(const std::string& text) {
  std::tm tm{};
  const char* end = strptime(text.c_str(), "%Y-%m-%dT%H:%M:%S", &tm);
  if (end == nullptr) return -1;
  return static_cast<long long>(timegm(&tm));
}

// Whether a rule's <domains> holds `domain` (<id>, or <id_range> with <min> and an optional <max>).
bool domains_hold(const tinyxml2::XMLElement* rule, int domain) {
  const auto* domains = rule->FirstChildElement("domains");
  if (domains == nullptr) return false;
  for (const auto* d = domains->FirstChildElement(); d != nullptr; d = d->NextSiblingElement()) {
    const std::string tag = d->Name();
    if (tag == "id" && d->GetText() != nullptr && std::atoi(d->GetText()) == domain) return true;
    if (tag == "id_range") {
      const std::string min = child_text(d, "min"), max = child_text(d, "max");
      if (min.empty() || std::atoi(min.c_str()) > domain) continue;
      if (max.empty() || std::atoi(max.c_str()) >= domain) return true;
    }
  }
  return false;
}

// Whether a rule's <publish> (or <subscribe>) criteria cover `topic` in the default partition, the
// only one fovea's endpoints use: topic expressions are fnmatch patterns, as Fast DDS matches them.
bool criteria_cover(const tinyxml2::XMLElement* rule, const char* kind, const std::string& topic) {
  for (const auto* c = rule->FirstChildElement(kind); c != nullptr;
       c = c->NextSiblingElement(kind)) {
    bool topic_matches = false;
    if (const auto* topics = c->FirstChildElement("topics")) {
      for (const auto* t = topics->FirstChildElement("topic"); t != nullptr;
           t = t->NextSiblingElement("topic")) {
        const char* expr = t->GetText();
        topic_matches |= expr != nullptr && fnmatch(expr, topic.c_str(), 0) == 0;
      }
    }
    if (!topic_matches) continue;
    const auto* partitions = c->FirstChildElement("partitions");
    if (partitions == nullptr) return true;
    for (const auto* p = partitions->FirstChildElement("partition"); p != nullptr;
         p = p->NextSiblingElement("partition")) {
      if (p->GetText() != nullptr && fnmatch(p->GetText(), "", 0) == 0) return true;
    }
  }
  return false;
}

}  // namespace

VerifiedPermissions apply_security(eprosima::fastdds::dds::DomainParticipantQos& qos,
                                   const std::string& dir, const std::string& identity) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw std::runtime_error("DDS Security: '" + dir + "' is not a folder of credentials" +
                             " (scripts/make-certs DIR makes one)");
  }
  const std::string identity_ca = dir + "/identity_ca.pem";
  const std::string permissions_ca = dir + "/permissions_ca.pem";
  const std::string governance = dir + "/governance.smime";
  const std::string own = dir + "/" + identity;
  if (!fs::is_directory(own, ec)) {
    throw std::runtime_error("DDS Security: no identity '" + identity + "' in '" + dir +
                             "' (no folder '" + own + "'; scripts/make-certs " + dir +
                             " --process " + identity + " makes it)");
  }
  const std::string cert_path = own + "/cert.pem";
  const std::string key_path = own + "/key.pem";
  const std::string permissions = own + "/permissions.smime";

  const X509Ptr ca = read_certificate(identity_ca);
  const X509Ptr cert = read_certificate(cert_path);
  if (X509_verify(cert.get(), X509_get0_pubkey(ca.get())) != 1) {
    ERR_clear_error();
    throw std::runtime_error("DDS Security: the certificate '" + cert_path +
                             "' is not signed by the identity CA '" + identity_ca + "'");
  }
  const std::string key_text = read_file(key_path);
  KeyPtr key(PEM_read_bio_PrivateKey(memory_bio(key_text).get(), nullptr, nullptr, nullptr));
  if (!key) {
    throw std::runtime_error("DDS Security: '" + key_path +
                             "' is not an unencrypted PEM private key" + openssl_error());
  }
  if (X509_check_private_key(cert.get(), key.get()) != 1) {
    ERR_clear_error();
    throw std::runtime_error("DDS Security: the key '" + key_path +
                             "' does not belong to the certificate '" + cert_path + "'");
  }
  const X509Ptr pca = read_certificate(permissions_ca);
  read_signed(governance, pca.get(), permissions_ca);
  VerifiedPermissions verified{dir, permissions,
                               read_signed(permissions, pca.get(), permissions_ca), cert_path,
                               subject_of(cert.get())};

  auto& p = qos.properties().properties();
  p.emplace_back("dds.sec.auth.plugin", "builtin.PKI-DH");
  p.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_ca", file_uri(identity_ca));
  p.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_certificate", file_uri(cert_path));
  p.emplace_back("dds.sec.auth.builtin.PKI-DH.private_key", file_uri(key_path));
  p.emplace_back("dds.sec.access.plugin", "builtin.Access-Permissions");
  p.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions_ca",
                 file_uri(permissions_ca));
  p.emplace_back("dds.sec.access.builtin.Access-Permissions.governance", file_uri(governance));
  p.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions", file_uri(permissions));
  p.emplace_back("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");

  // Protected endpoints do not share data (no data-sharing pools: the reader would read the
  // writer's plaintext in place), so a secured image travels by the shared-memory transport, whose
  // default 512 KB segment lost most 1.8 MB stereo pairs here (a monitor received none, the vision
  // side 1 pair in 3), or by UDP with 212 KB socket buffers (fastdds.md: half lost). Room for 8
  // pairs in the segment and 4 MB socket buffers, unless a participant profile set transports.
  auto& transport = qos.transport();
  if (transport.use_builtin_transports && transport.user_transports.empty()) {
    namespace rtps = eprosima::fastdds::rtps;
    auto shm = std::make_shared<rtps::SharedMemTransportDescriptor>();
    shm->segment_size(16 * 1024 * 1024);
    auto udp = std::make_shared<rtps::UDPv4TransportDescriptor>();
    udp->sendBufferSize = 4 * 1024 * 1024;
    udp->receiveBufferSize = 4 * 1024 * 1024;
    transport.use_builtin_transports = false;
    transport.user_transports.push_back(shm);
    transport.user_transports.push_back(udp);
  }
  return verified;
}

std::vector<Diagnostic> check_permissions(const VerifiedPermissions& verified,
                                          const ProcessAccess& access, int domain) {
  const std::string& path = verified.path;
  const std::string& xml = verified.xml;
  const std::string& subject = verified.subject;
  const std::string remake =
      "scripts/make-certs " + verified.dir +
      " --graph GRAPH (with the --arg values it runs with) grants each process what "
      "it uses (fovea access GRAPH lists it)";
  auto fail = [&](std::string why) {
    return std::vector<Diagnostic>{{{}, "DDS Security: the permissions '" + path + "' " + why}};
  };

  tinyxml2::XMLDocument doc;
  if (doc.Parse(xml.c_str(), xml.size()) != tinyxml2::XML_SUCCESS) {
    return fail("are not XML: line " + std::to_string(doc.ErrorLineNum()) + ": " + doc.ErrorStr());
  }
  const auto* root = doc.RootElement();
  const auto* permissions = root == nullptr ? nullptr : root->FirstChildElement("permissions");
  const tinyxml2::XMLElement* grant = nullptr;
  for (const auto* g = permissions == nullptr ? nullptr : permissions->FirstChildElement("grant");
       g != nullptr && grant == nullptr; g = g->NextSiblingElement("grant")) {
    if (name_parts(child_text(g, "subject_name")) == name_parts(subject)) grant = g;
  }
  if (grant == nullptr)
    return fail("have no <grant> whose <subject_name> is '" + subject + "' (" +
                verified.certificate + "'s)");
  const auto* validity = grant->FirstChildElement("validity");
  const long long now = static_cast<long long>(std::time(nullptr));
  const std::string not_before = child_text(validity, "not_before"),
                    not_after = child_text(validity, "not_after");
  if (utc_seconds(not_before) < 0 || utc_seconds(not_after) < 0) {
    return fail("grant '" + subject + "' has no valid <validity> (not_before '" + not_before +
                "', not_after '" + not_after + "')");
  }
  if (now < utc_seconds(not_before)) return fail("are not valid before " + not_before + " (UTC)");
  if (now > utc_seconds(not_after)) return fail("expired at " + not_after + " (UTC); " + remake);
  // Fast DDS 2.9's order (Permissions.cpp, check_create_datawriter and the others): the first rule
  // whose domains hold the domain and whose criteria cover the topic decides; when none does, the
  // endpoint is refused: the grant's <default> is not read for endpoints (security_test shows it).
  auto allowed = [&](const char* kind, const std::string& topic) {
    for (const auto* rule = grant->FirstChildElement(); rule != nullptr;
         rule = rule->NextSiblingElement()) {
      const std::string tag = rule->Name();
      if (tag != "allow_rule" && tag != "deny_rule") continue;
      if (domains_hold(rule, domain) && criteria_cover(rule, kind, topic))
        return tag == "allow_rule";
    }
    return false;
  };
  std::vector<Diagnostic> out;
  auto check = [&](const std::vector<TopicUse>& uses, const char* kind, const char* verb) {
    for (const auto& use : uses) {
      if (allowed(kind, use.topic)) continue;
      out.push_back({use.where, "DDS Security: identity '" + access.identity + "' may not " + verb +
                                    " '" + use.topic + "' (" + use.what + ") on domain " +
                                    std::to_string(domain)});
    }
  };
  check(access.publish, "publish", "publish");
  check(access.subscribe, "subscribe", "subscribe to");
  if (!out.empty()) {
    out.push_back({{},
                   "DDS Security: the permissions '" + path + "' do not grant " +
                       std::to_string(out.size()) + (out.size() == 1 ? " topic" : " topics") +
                       " that identity '" + access.identity + "' uses; " + remake});
  }
  return out;
}

}  // namespace fovea::dds
