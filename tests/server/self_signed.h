// A self-signed certificate for "localhost" made with OpenSSL, for the TLS test.
#pragma once

#include <string>

namespace autorig::server::testing {

struct CertificateAndKey {
  std::string certificate_pem;
  std::string private_key_pem;
};

CertificateAndKey make_self_signed_localhost();

}  // namespace autorig::server::testing
