// HttpListener in process: address parsing, binding, serving, refusing a taken port, TLS errors.
#include "server/http_listener.h"

#include "gtest/gtest.h"
#include "httplib.h"
#include "tests/gateway/http_client.h"

namespace sparseplan::server {
namespace {

TEST(ParseHostPortTest, AcceptsHostsAndBracketedIpv6) {
  std::string host;
  int port = -1;
  ASSERT_TRUE(ParseHostPort("127.0.0.1:8080", "http-listen", &host, &port).ok());
  EXPECT_EQ(host, "127.0.0.1");
  EXPECT_EQ(port, 8080);
  ASSERT_TRUE(ParseHostPort("[::1]:0", "http-listen", &host, &port).ok());
  EXPECT_EQ(host, "::1");
  EXPECT_EQ(port, 0);
  ASSERT_TRUE(ParseHostPort("localhost:9464", "metrics-listen", &host, &port).ok());
  EXPECT_EQ(host, "localhost");
}

TEST(ParseHostPortTest, RejectsMalformedAddressesNamingTheFlag) {
  std::string host;
  int port = 0;
  for (const char* bad :
       {"nowhere", ":80", "::1:80", "[::1]", "127.0.0.1:http", "127.0.0.1:70000", "[]:80"}) {
    const absl::Status st = ParseHostPort(bad, "http-listen", &host, &port);
    EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_EQ(st.message().rfind("http-listen: ", 0), 0u) << st;
  }
}

TEST(HttpListenerTest, ServesRoutesAndRefusesATakenPort) {
  HttpListenerOptions options;
  options.listen = "127.0.0.1:0";
  options.flag = "test-listen";
  auto listener = HttpListener::Start(options, [](httplib::Server& server) {
    server.Get("/hello",
               [](const httplib::Request&, httplib::Response& res) { res.set_content("hi", "text/plain"); });
  });
  ASSERT_TRUE(listener.ok()) << listener.status();
  const int port = (*listener)->port();
  ASSERT_GT(port, 0);
  const auto r = testing::Get("http://127.0.0.1:" + std::to_string(port) + "/hello");
  EXPECT_EQ(r.status, 200) << r.error;
  EXPECT_EQ(r.body, "hi");

  options.listen = "127.0.0.1:" + std::to_string(port);
  auto second = HttpListener::Start(options, [](httplib::Server&) {});
  EXPECT_EQ(second.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_NE(second.status().message().find("test-listen: cannot bind"), absl::string_view::npos);

  (*listener)->Stop();
  (*listener)->Stop();  // idempotent
  EXPECT_EQ(testing::Get("http://127.0.0.1:" + std::to_string(port) + "/hello").status, 0);
}

TEST(HttpListenerTest, UnreadableTlsFilesAreInvalidArgument) {
  HttpListenerOptions options;
  options.listen = "127.0.0.1:0";
  options.tls.cert_file = "/nonexistent/cert.pem";
  options.tls.key_file = "/nonexistent/key.pem";
  auto listener = HttpListener::Start(options, [](httplib::Server&) {});
  EXPECT_EQ(listener.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(listener.status().message().find("tls-cert"), absl::string_view::npos) << listener.status();
}

}  // namespace
}  // namespace sparseplan::server
