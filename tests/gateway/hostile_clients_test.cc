// HttpListener against slow and hostile clients, in process over raw sockets on loopback: connections
// that trickle a head a byte at a time hold no worker (normal requests are served meanwhile) and are
// answered 408 at the head deadline; conflicting, negative or over-limit Content-Length is refused with
// 400/413 from the head alone, before any body byte; pipelined requests are answered in order; the
// framing rules themselves (RequestHeadLength, CheckRequestHead) are checked directly.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "gtest/gtest.h"
#include "httplib.h"
#include "server/http_head.h"
#include "server/http_listener.h"
#include "tests/gateway/http_client.h"

namespace sparseplan::server {
namespace {

using Clock = std::chrono::steady_clock;

// A raw TCP connection to 127.0.0.1:port.
class Raw {
 public:
  explicit Raw(int port) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ok_ = connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0;
  }
  ~Raw() { close(fd_); }
  bool ok() const { return ok_; }
  bool Send(const std::string& bytes) {
    return send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(bytes.size());
  }
  // Everything until the peer closes, `until` appears `times` times, or `timeout_ms` passes.
  std::string Read(int timeout_ms, const std::string& until = "", int times = 1) {
    std::string got;
    const auto end = Clock::now() + std::chrono::milliseconds(timeout_ms);
    while (Clock::now() < end) {
      pollfd p{fd_, POLLIN, 0};
      const int left =
          static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now()).count());
      if (poll(&p, 1, std::max(1, left)) <= 0) continue;
      char buf[4096];
      const ssize_t n = recv(fd_, buf, sizeof(buf), 0);
      if (n <= 0) break;
      got.append(buf, static_cast<size_t>(n));
      if (!until.empty()) {
        int found = 0;
        for (size_t at = got.find(until); at != std::string::npos; at = got.find(until, at + 1)) ++found;
        if (found >= times) break;
      }
    }
    return got;
  }

 private:
  int fd_ = -1;
  bool ok_ = false;
};

class HostileClientsTest : public ::testing::Test {
 protected:
  void Start(HttpListenerOptions options) {
    options.listen = "127.0.0.1:0";
    auto listener = HttpListener::Start(options, [](httplib::Server& server) {
      server.Get("/hello", [](const httplib::Request& req, httplib::Response& res) {
        res.set_content("hi " + req.get_param_value("i"), "text/plain");
      });
      server.Post("/echo", [](const httplib::Request& req, httplib::Response& res,
                              const httplib::ContentReader& read) {
        std::string body;
        read([&body](const char* d, size_t n) {
          body.append(d, n);
          return true;
        });
        res.set_content(body, "text/plain");
      });
    });
    ASSERT_TRUE(listener.ok()) << listener.status();
    listener_ = std::move(*listener);
  }
  int port() const { return listener_->port(); }
  // `n` GET /hello requests one after another, each answered 200 with its own body; the slowest's seconds.
  double ServeNormalRequests(int n) const {
    double worst = 0;
    for (int i = 0; i < n; ++i) {
      const auto t0 = Clock::now();
      const auto r =
          testing::Get("http://127.0.0.1:" + std::to_string(port()) + "/hello?i=" + std::to_string(i));
      worst = std::max(worst, std::chrono::duration<double>(Clock::now() - t0).count());
      EXPECT_EQ(r.status, 200) << r.error;
      EXPECT_EQ(r.body, "hi " + std::to_string(i));
    }
    return worst;
  }
  std::unique_ptr<HttpListener> listener_;
};

TEST_F(HostileClientsTest, TricklingHeadsHoldNoWorkerAndGet408AtTheDeadline) {
  HttpListenerOptions options;
  options.threads = 2;
  options.header_timeout_s = 4;
  Start(options);
  // 50 connections send a head one byte every 100 ms (slower than the head deadline allows).
  const std::string head =
      "GET /hello HTTP/1.1\r\nHost: x\r\nX-Padding: "
      "aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa\r\n\r\n";
  std::vector<std::unique_ptr<Raw>> slow;
  for (int i = 0; i < 50; ++i) slow.push_back(std::make_unique<Raw>(port()));
  std::atomic<bool> stop{false};
  std::thread trickle([&] {
    for (size_t b = 0; b < head.size() && !stop; ++b) {
      for (auto& s : slow) s->Send(head.substr(b, 1));
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  // Meanwhile normal requests are served at once (2 workers; 50 trickling connections).
  const double worst = ServeNormalRequests(20);
  EXPECT_LT(worst, 2.0) << "a normal request waited behind trickling connections";
  // At the head deadline each trickling connection is answered 408 and closed.
  const std::string answer = slow.front()->Read(8000);
  stop = true;
  trickle.join();
  EXPECT_EQ(answer.rfind("HTTP/1.1 408 ", 0), 0u) << answer;
  EXPECT_NE(answer.find("not complete within 4 s"), std::string::npos) << answer;
}

TEST_F(HostileClientsTest, TricklingBodiesHoldNoWorkerAndGet408AtTheDeadline) {
  HttpListenerOptions options;
  options.threads = 2;
  options.read_timeout_s = 3;
  Start(options);
  // 20 connections send a whole head at once, then their 200-byte bodies one byte every 100 ms.
  const std::string head = "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 200\r\n\r\n";
  std::vector<std::unique_ptr<Raw>> slow;
  for (int i = 0; i < 20; ++i) {
    slow.push_back(std::make_unique<Raw>(port()));
    ASSERT_TRUE(slow.back()->Send(head));
  }
  std::atomic<bool> stop{false};
  std::thread trickle([&] {
    for (int b = 0; b < 200 && !stop; ++b) {
      for (auto& s : slow) s->Send("x");
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  });
  // Meanwhile normal requests, a chunked body among them, are served at once (2 workers).
  const double worst = ServeNormalRequests(20);
  Raw chunked(port());
  ASSERT_TRUE(
      chunked.Send("POST /echo HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\nConnection: close\r\n\r\n"
                   "4\r\nabcd\r\n3;ext=1\r\nefg\r\n0\r\n\r\n"));
  const std::string echoed = chunked.Read(3000);
  EXPECT_NE(echoed.find("abcdefg"), std::string::npos) << echoed;
  EXPECT_LT(worst, 2.0) << "a normal request waited behind connections trickling their bodies";
  // At the body deadline each trickling connection is answered 408 and closed.
  const std::string answer = slow.front()->Read(8000);
  stop = true;
  trickle.join();
  EXPECT_EQ(answer.rfind("HTTP/1.1 408 ", 0), 0u) << answer;
  EXPECT_NE(answer.find("request body: not complete within 3 s"), std::string::npos) << answer;
}

TEST_F(HostileClientsTest, BadFramingIsRefusedFromTheHeadBeforeAnyBody) {
  HttpListenerOptions options;
  options.max_body_bytes = 1024;
  Start(options);
  struct Case {
    std::string head;
    std::string status, message;
  };
  const std::vector<Case> cases = {
      {"POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nContent-Length: 6\r\n\r\n", "400",
       "Content-Length: given twice with different values (5 and 6)"},
      {"POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: -1\r\n\r\n", "400",
       "Content-Length: '-1' is not a number"},
      {"POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 100000000\r\n\r\n", "413",
       "100000000 bytes is larger than the limit of 1024 bytes"},
      {"POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nTransfer-Encoding: chunked\r\n\r\n", "400",
       "not allowed together with Transfer-Encoding"},
      {"NONSENSE\r\n\r\n", "400", "request line: expected"},
  };
  for (const Case& c : cases) {
    Raw raw(port());
    ASSERT_TRUE(raw.ok());
    const auto t0 = Clock::now();
    ASSERT_TRUE(raw.Send(c.head));  // no body follows: the answer must not wait for one
    const std::string answer = raw.Read(3000);
    EXPECT_LT(Clock::now() - t0, std::chrono::seconds(2)) << c.head;
    EXPECT_EQ(answer.rfind("HTTP/1.1 " + c.status + " ", 0), 0u) << c.head << "\n" << answer;
    EXPECT_NE(answer.find(c.message), std::string::npos) << answer;
    EXPECT_NE(answer.find("Connection: close"), std::string::npos) << answer;
  }
  // Identical duplicates are one length: served.
  Raw same(port());
  ASSERT_TRUE(
      same.Send("POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 5\r\nContent-Length: 5\r\n\r\nhello"));
  const std::string answer = same.Read(3000, "hello");
  EXPECT_EQ(answer.rfind("HTTP/1.1 200 ", 0), 0u) << answer;
}

TEST_F(HostileClientsTest, PipelinedRequestsAreAnsweredInOrder) {
  Start(HttpListenerOptions{});
  Raw raw(port());
  ASSERT_TRUE(raw.ok());
  ASSERT_TRUE(
      raw.Send("GET /hello?i=1 HTTP/1.1\r\nHost: x\r\n\r\n"
               "POST /echo HTTP/1.1\r\nHost: x\r\nContent-Length: 4\r\n\r\nbody"
               "GET /hello?i=3 HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n"));
  const std::string answer = raw.Read(5000, "HTTP/1.1 200", 3);
  const std::string rest = answer + raw.Read(2000);  // the last body, then the close
  const size_t a = rest.find("hi 1"), b = rest.find("body"), c = rest.find("hi 3");
  ASSERT_NE(a, std::string::npos) << rest;
  ASSERT_NE(b, std::string::npos) << rest;
  ASSERT_NE(c, std::string::npos) << rest;
  EXPECT_LT(a, b);
  EXPECT_LT(b, c);
}

TEST(HttpHeadTest, FindsTheEndOfAHeadWithCrlfOrBareLf) {
  EXPECT_EQ(RequestHeadLength("GET / HTTP/1.1\r\nHost: x\r\n"), 0u);
  EXPECT_EQ(RequestHeadLength("GET / HTTP/1.1\r\nHost: x\r\n\r\nbody"), 27u);
  EXPECT_EQ(RequestHeadLength("GET / HTTP/1.1\nHost: x\n\nbody"), 24u);
  EXPECT_EQ(RequestHeadLength(""), 0u);
}

TEST(HttpHeadTest, ChecksFramingHeaders) {
  EXPECT_TRUE(CheckRequestHead("GET / HTTP/1.1\r\nHost: x\r\n\r\n", 10).ok());
  EXPECT_TRUE(CheckRequestHead("POST / HTTP/1.1\r\ncontent-length: 10\r\n\r\n", 10).ok());
  EXPECT_TRUE(CheckRequestHead("POST / HTTP/1.1\r\nTransfer-Encoding: chunked\r\n\r\n", 10).ok());
  EXPECT_EQ(CheckRequestHead("POST / HTTP/1.1\r\nContent-Length: 11\r\n\r\n", 10).code(),
            absl::StatusCode::kResourceExhausted);
  for (const char* bad :
       {"POST / HTTP/1.1\r\nContent-Length: 1 1\r\n\r\n", "POST / HTTP/1.1\r\nContent-Length:\r\n\r\n",
        "POST / HTTP/1.1\r\nContent-Length: 0x10\r\n\r\n", "POST / HTTP/1.1\r\nContent-Length : 3\r\n\r\n",
        "POST / HTTP/1.1\r\nTransfer-Encoding: gzip\r\n\r\n", "POST / HTTP/1.1\r\nno colon\r\n\r\n",
        "GET /\r\n\r\n", "GET / SPDY/3\r\n\r\n"}) {
    EXPECT_EQ(CheckRequestHead(bad, 1 << 20).code(), absl::StatusCode::kInvalidArgument) << bad;
  }
}

TEST(HttpHeadTest, FindsWhereABodyEnds) {
  const std::string fixed = "POST / HTTP/1.1\r\nContent-Length: 4\r\n\r\n";
  EXPECT_EQ(BufferedBodyLength(fixed, "abc"), std::nullopt);
  EXPECT_EQ(BufferedBodyLength(fixed, "abcdGET"), 4u);
  EXPECT_EQ(BufferedBodyLength("GET / HTTP/1.1\r\nHost: x\r\n\r\n", "GET / HTTP"), 0u);
  const std::string chunked = "POST / HTTP/1.1\r\ntransfer-encoding: Chunked\r\n\r\n";
  const std::string body = "4\r\nab\r\n\r\nA;x=y\r\n0123456789\r\n0\r\nTrailer: t\r\n\r\n";
  EXPECT_EQ(BufferedBodyLength(chunked, body + "next"), body.size());
  // Every proper prefix is incomplete, and a scan resumed piece by piece gives the same end.
  size_t scanned = 0;
  for (size_t n = 0; n < body.size(); ++n) {
    EXPECT_EQ(BufferedBodyLength(chunked, body.substr(0, n)), std::nullopt) << n;
    EXPECT_EQ(BufferedBodyLength(chunked, body.substr(0, n), &scanned), std::nullopt) << n;
  }
  EXPECT_EQ(BufferedBodyLength(chunked, body, &scanned), body.size());
  // Malformed size lines count as complete: the handler's parser refuses them.
  EXPECT_EQ(BufferedBodyLength(chunked, "zz\r\nab"), 6u);
}

}  // namespace
}  // namespace sparseplan::server
