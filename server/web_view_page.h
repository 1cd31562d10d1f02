// The live web view's page: one static HTML document (inline CSS, vanilla JavaScript, inline SVG; no
// build toolchain, nothing fetched from elsewhere) that the JSON gateway serves at GET /view. It holds no
// data: it polls GET /v1/view/sessions and GET /v1/view/sessions/{id} (server/web_view.h) every 500 ms
// with the API key it was given (`/view#key=KEY` or `/view?key=KEY`, kept in sessionStorage and sent as
// x-api-key; removed from the address bar at once), and draws the models, the sessions and, for the
// chosen session (`#session=ID`, else the most recently used), its latest frame with the kept-token mask
// over it, the plan's costs, the drop ratio and latency percentiles.
#ifndef SPARSEPLAN_SERVER_WEB_VIEW_PAGE_H_
#define SPARSEPLAN_SERVER_WEB_VIEW_PAGE_H_

#include <string_view>

namespace sparseplan::server {

// The page's HTML (UTF-8), a static string. Thread-safe.
std::string_view WebViewPage();

// The Content-Security-Policy the page is served with: its own inline script and style, data: images
// (the frames), fetches to the same origin only.
inline constexpr char kWebViewContentSecurityPolicy[] =
    "default-src 'none'; script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src data:; "
    "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'";

}  // namespace sparseplan::server

#endif  // SPARSEPLAN_SERVER_WEB_VIEW_PAGE_H_
