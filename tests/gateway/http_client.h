// A small libcurl client for the gateway tests: one request, the whole answer.
#ifndef SPARSEPLAN_TESTS_GATEWAY_HTTP_CLIENT_H_
#define SPARSEPLAN_TESTS_GATEWAY_HTTP_CLIENT_H_

#include <map>
#include <string>
#include <vector>

namespace sparseplan::testing {

struct HttpRequest {
  std::string method = "GET";
  std::string url;
  std::string body;                  // sent when non-empty (Content-Type: application/json)
  std::vector<std::string> headers;  // "Name: value"
  std::string ca_file;               // HTTPS: trust this CA (PEM)
  double timeout_s = 60;
};

struct HttpResponse {
  long status = 0;  // 0: no HTTP answer (see error)
  std::string body;
  std::map<std::string, std::string> headers;  // names lowercased
  std::string error;                           // curl's message when the transfer failed
};

HttpResponse Fetch(const HttpRequest& request);

// Shorthands.
HttpResponse Get(const std::string& url, const std::vector<std::string>& headers = {});
HttpResponse Post(const std::string& url, const std::string& body,
                  const std::vector<std::string>& headers = {});

}  // namespace sparseplan::testing

#endif  // SPARSEPLAN_TESTS_GATEWAY_HTTP_CLIENT_H_
