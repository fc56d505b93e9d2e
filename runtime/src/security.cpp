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

#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>

#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>

#include "dds.hpp"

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

// An S/MIME document (governance, permissions) whose signature the permissions CA made.
void check_signed(const std::string& path, X509* ca, const std::string& ca_path) {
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
  if (PKCS7_verify(p7.get(), nullptr, store.get(), content, nullptr, PKCS7_TEXT) != 1) {
    throw std::runtime_error("DDS Security: '" + path + "' is not signed by the permissions CA '" +
                             ca_path + "'" + openssl_error());
  }
}

std::string file_uri(const std::string& path) {
  return "file://" + fs::absolute(path).lexically_normal().string();
}

}  // namespace

void apply_security(eprosima::fastdds::dds::DomainParticipantQos& qos, const std::string& dir,
                    const std::string& identity) {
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
  check_signed(governance, pca.get(), permissions_ca);
  check_signed(permissions, pca.get(), permissions_ca);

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
}

}  // namespace fovea::dds
