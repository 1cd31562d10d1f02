#include "server/web_view_page.h"

namespace sparseplan::server {
namespace {

// Everything a client sends (session ids, model names) reaches the DOM as text (textContent,
// setAttribute), never as markup.
constexpr char kPage[] = R"sparseplan_page(<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="referrer" content="no-referrer">
<title>sparseplan live view</title>
<style>
  :root { --bg: #f5f6f8; --card: #fff; --ink: #1d2430; --muted: #667085; --line: #d9dee7;
          --accent: #1f6feb; --best: #d9480f; --kept: #2f9e44; }
  * { box-sizing: border-box; }
  body { margin: 0; font: 14px/1.4 "DejaVu Sans", system-ui, sans-serif; background: var(--bg); color: var(--ink); }
  header { display: flex; align-items: baseline; gap: 16px; padding: 10px 20px; background: #18202c; color: #fff; }
  header h1 { margin: 0; font-size: 18px; font-weight: 600; }
  #status { color: #b8c2d3; font-size: 12px; }
  #status.error { color: #ffa8a8; }
  main { display: grid; grid-template-columns: 330px 1fr; gap: 16px; padding: 16px 20px; }
  section { background: var(--card); border: 1px solid var(--line); border-radius: 6px; padding: 12px 14px; margin-bottom: 16px; }
  h2 { margin: 0 0 8px; font-size: 15px; }
  h3 { margin: 0 0 6px; font-size: 13px; color: var(--muted); font-weight: 600; }
  table { border-collapse: collapse; width: 100%; font-size: 12px; }
  th, td { text-align: left; padding: 3px 6px; border-bottom: 1px solid var(--line); white-space: nowrap; }
  th { color: var(--muted); font-weight: 600; }
  td.id { max-width: 150px; overflow: hidden; text-overflow: ellipsis; }
  tr.session { cursor: pointer; }
  tr.session:hover { background: #eef3fb; }
  tr.session.chosen { background: #dbe7fb; }
  .empty { color: var(--muted); font-style: italic; }
  .facts { display: grid; grid-template-columns: repeat(4, minmax(110px, 1fr)); gap: 8px; margin-bottom: 12px; }
  .fact { background: var(--bg); border-radius: 4px; padding: 6px 8px; }
  .fact .label { display: block; font-size: 11px; color: var(--muted); }
  .fact .value { font-size: 16px; font-weight: 600; font-variant-numeric: tabular-nums; }
  .panels { display: grid; grid-template-columns: 340px 1fr; gap: 16px; }
  #frame { width: 320px; height: 320px; background: #000; border-radius: 4px; display: block; }
  #frame image { image-rendering: pixelated; }
  .dropped { fill: rgba(10, 14, 20, 0.72); }
  .kept { fill: none; stroke: #69db7c; stroke-width: 0.06; }
  .cost-bar { fill: var(--accent); }
  .cost-bar.best { fill: var(--best); }
  .axis { stroke: var(--line); stroke-width: 1; }
  .chart-label { font-size: 10px; fill: var(--muted); }
  .latency-line { fill: none; stroke: var(--accent); stroke-width: 1.5; }
  .legend { font-size: 12px; color: var(--muted); margin-top: 6px; }
  #session-id { font-family: "DejaVu Sans Mono", monospace; word-break: break-all; }
  #key-section { display: none; }
  #key-section.shown { display: block; }
  #key-form { display: flex; gap: 8px; align-items: center; margin-bottom: 4px; }
  #key-form input { flex: 1; padding: 4px 6px; }
</style>
</head>
<body>
<header><h1>sparseplan live view</h1><span id="status">connecting…</span></header>
<main>
  <div>
    <section id="key-section">
      <h2>API key needed</h2>
      <form id="key-form" autocomplete="off">
        <label for="key-input">API key</label><input id="key-input" type="password">
        <button type="submit">Use</button>
      </form>
      <div id="key-note" class="legend">The key stays in this tab (sessionStorage).</div>
    </section>
    <section>
      <h2>Models</h2>
      <table><thead><tr><th>name</th><th>version</th><th>state</th><th>image</th><th>patches</th></tr></thead>
        <tbody id="models"></tbody></table>
    </section>
    <section>
      <h2>Sessions <span id="sessions-held" class="legend"></span></h2>
      <table><thead><tr><th>id</th><th>model</th><th>steps</th><th>drop</th><th>p50 ms</th></tr></thead>
        <tbody id="sessions"></tbody></table>
    </section>
  </div>
  <div>
    <section id="session-panel">
      <h2>Session <span id="session-id" data-session="">none</span></h2>
      <div id="session-note" class="legend"></div>
      <div class="facts">
        <div class="fact"><span class="label">model</span><span class="value" id="session-model">–</span></div>
        <div class="fact"><span class="label">step (observations)</span><span class="value" id="step">–</span></div>
        <div class="fact"><span class="label">timestep</span><span class="value" id="timestep">–</span></div>
        <div class="fact"><span class="label">drop ratio</span><span class="value" id="drop-ratio">–</span></div>
        <div class="fact"><span class="label">tokens kept</span><span class="value" id="tokens-kept">–</span></div>
        <div class="fact"><span class="label">observed cost</span><span class="value" id="observed-cost">–</span></div>
        <div class="fact"><span class="label">plan</span><span class="value" id="plan-kind">–</span></div>
        <div class="fact"><span class="label">selector</span><span class="value" id="selector">–</span></div>
      </div>
      <div class="panels">
        <div>
          <h3>Latest frame, kept tokens outlined</h3>
          <svg id="frame" viewBox="0 0 1 1" role="img" aria-label="latest frame with the kept-token mask"></svg>
          <div id="frame-legend" class="legend"></div>
        </div>
        <div>
          <h3 id="costs-title">Costs of the last plan</h3>
          <svg id="candidate-costs" width="100%" height="170" viewBox="0 0 520 170" preserveAspectRatio="none"
               role="img" aria-label="costs of the last plan"></svg>
          <div id="costs-legend" class="legend"></div>
          <h3 style="margin-top:14px">Server latency per observation (ms)</h3>
          <div class="facts">
            <div class="fact"><span class="label">p50</span><span class="value" id="latency-p50">–</span></div>
            <div class="fact"><span class="label">p90</span><span class="value" id="latency-p90">–</span></div>
            <div class="fact"><span class="label">p99</span><span class="value" id="latency-p99">–</span></div>
            <div class="fact"><span class="label">last (queue / imagine)</span><span class="value" id="latency-last">–</span></div>
          </div>
          <svg id="latency-chart" width="100%" height="90" viewBox="0 0 520 90" preserveAspectRatio="none"
               role="img" aria-label="recent latencies"></svg>
          <div id="latency-legend" class="legend"></div>
        </div>
      </div>
    </section>
  </div>
</main>
<script>
'use strict';
const SVG = 'http://www.w3.org/2000/svg';
const KEY_ITEM = 'sparseplan.view.key';
const view = { key: sessionStorage.getItem(KEY_ITEM) || '', chosen: '' };

// ?key= or #key= (the fragment never reaches a server), then out of the address bar and history.
(function readAddress() {
  for (const params of [new URLSearchParams(location.search), new URLSearchParams(location.hash.slice(1))]) {
    if (params.has('key')) { view.key = params.get('key'); sessionStorage.setItem(KEY_ITEM, view.key); }
    if (params.has('session')) view.chosen = params.get('session');
  }
  showChosenInAddress();
})();

function showChosenInAddress() {
  const hash = view.chosen ? '#session=' + encodeURIComponent(view.chosen) : '';
  history.replaceState(null, '', location.pathname + hash);
}

const byId = (id) => document.getElementById(id);
function setText(id, text) { byId(id).textContent = text; }
function fixed(x, digits) { return typeof x === 'number' && isFinite(x) ? x.toFixed(digits) : '–'; }
function svgEl(name, attrs, parent) {
  const el = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  if (parent) parent.appendChild(el);
  return el;
}
function clear(el) { while (el.firstChild) el.removeChild(el.firstChild); }

async function fetchJson(path) {
  const headers = view.key ? { 'x-api-key': view.key } : {};
  const r = await fetch(path, { headers, cache: 'no-store' });
  let body = null;
  try { body = await r.json(); } catch (e) { body = null; }
  if (!r.ok) {
    const err = new Error(body && body.message ? body.message : 'HTTP ' + r.status);
    err.status = r.status;
    throw err;
  }
  return body;
}

function renderModels(models) {
  const tbody = byId('models');
  clear(tbody);
  if (!models.length) {
    const td = tbody.insertRow().insertCell();
    td.colSpan = 5; td.className = 'empty'; td.textContent = 'no model loaded';
  }
  for (const m of models) {
    const row = tbody.insertRow();
    for (const v of [m.name, m.version, m.state, m.imageSize + ' px', m.numPatches]) row.insertCell().textContent = v;
  }
}

function renderSessions(list, shown) {
  const tbody = byId('sessions');
  clear(tbody);
  setText('sessions-held', '(' + list.sessionsHeld + ' held)');
  if (!list.sessions.length) {
    const td = tbody.insertRow().insertCell();
    td.colSpan = 5; td.className = 'empty'; td.textContent = 'no active session';
  }
  for (const s of list.sessions) {
    const row = tbody.insertRow();
    row.className = 'session' + (s.id === shown ? ' chosen' : '');
    row.setAttribute('data-session', s.id);
    const id = row.insertCell(); id.className = 'id'; id.textContent = s.id; id.title = s.id;
    row.insertCell().textContent = s.model + ' v' + s.version;
    row.insertCell().textContent = s.observations;
    row.insertCell().textContent = fixed(s.dropRatio, 2);
    row.insertCell().textContent = fixed(s.latencyMs.p50, 1);
    row.addEventListener('click', () => { view.chosen = s.id; showChosenInAddress(); schedule(0); });
  }
}

// The frame with a G x G grid over it: dropped patches darkened, kept ones outlined.
function renderFrame(latest) {
  const svg = byId('frame');
  clear(svg);
  const t = latest.tokens, g = Math.max(1, t.grid);
  svg.setAttribute('viewBox', '0 0 ' + g + ' ' + g);
  if (latest.frame) {
    svgEl('image', { href: 'data:image/png;base64,' + latest.frame.png, x: 0, y: 0, width: g, height: g,
                     preserveAspectRatio: 'none' }, svg);
  }
  if (t.singleToken) {
    setText('frame-legend', 'CLS-token model: one token per frame, no patch mask');
    return;
  }
  const kept = new Set(t.kept);
  for (let p = 0; p < t.total; ++p) {
    svgEl('rect', { x: p % g, y: Math.floor(p / g), width: 1, height: 1,
                    class: kept.has(p) ? 'kept' : 'dropped', 'data-patch': p }, svg);
  }
  setText('frame-legend', kept.size + ' of ' + t.total + ' patch tokens kept (' + g + ' x ' + g +
          ' grid); frame at timestep ' + latest.timestep);
}

function renderCosts(plan) {
  const svg = byId('candidate-costs');
  clear(svg);
  const costs = plan.costs, W = 520, H = 170, pad = 22;
  setText('costs-title', plan.kind === 'ranking' ? 'Candidate costs of the last plan (robot proposals)'
                                                 : 'Candidate costs of the last plan (last CEM iteration, lowest first)');
  if (!costs.length) { setText('costs-legend', 'no costs'); return; }
  const lo = Math.min(...costs), hi = Math.max(...costs);
  const base = lo - (hi - lo) * 0.1 - 1e-6, span = hi - base;
  const w = (W - 2 * pad) / costs.length;
  svgEl('line', { x1: pad, y1: H - pad, x2: W - pad, y2: H - pad, class: 'axis' }, svg);
  costs.forEach((c, i) => {
    const h = Math.max(1, (H - 2 * pad) * (c - base) / span);
    const bar = svgEl('rect', { x: pad + i * w + w * 0.1, y: H - pad - h, width: Math.max(1, w * 0.8), height: h,
                                class: 'cost-bar' + (i === plan.bestIndex || (plan.kind !== 'ranking' && i === 0) ? ' best' : ''),
                                'data-cost': c }, svg);
    svgEl('title', {}, bar).textContent = (plan.kind === 'ranking' ? 'candidate ' : 'rank ') + i + ': ' + c;
  });
  const label = (text, x, y, anchor) => {
    svgEl('text', { x, y, class: 'chart-label', 'text-anchor': anchor }, svg).textContent = text;
  };
  label(fixed(hi, 3), pad, 12, 'start');
  label(fixed(lo, 3), pad, H - 6, 'start');
  label(costs.length + ' candidates', W - pad, H - 6, 'end');
  setText('costs-legend', plan.kind === 'ranking'
      ? 'best: candidate ' + plan.bestIndex + ' at ' + fixed(costs[plan.bestIndex], 4) + ' (highlighted)'
      : plan.cemIterations + ' CEM iterations; best cost per iteration ' +
        plan.iterationBest.map((c) => fixed(c, 4)).join(', '));
}

function renderLatency(latency, latest) {
  setText('latency-p50', fixed(latency.p50, 1));
  setText('latency-p90', fixed(latency.p90, 1));
  setText('latency-p99', fixed(latency.p99, 1));
  setText('latency-last', latest ? fixed(latest.timingsMs.queue, 1) + ' / ' + fixed(latest.timingsMs.imagine, 1) : '–');
  const svg = byId('latency-chart');
  clear(svg);
  const ms = latency.recent || [], W = 520, H = 90, pad = 6;
  setText('latency-legend', 'last ' + latency.count + ' observations');
  if (ms.length < 2) return;
  const hi = Math.max(...ms) || 1;
  const points = ms.map((v, i) => (pad + i * (W - 2 * pad) / (ms.length - 1)).toFixed(1) + ',' +
                                  (H - pad - (H - 2 * pad) * v / hi).toFixed(1));
  svgEl('polyline', { points: points.join(' '), class: 'latency-line' }, svg);
  svgEl('text', { x: pad, y: 12, class: 'chart-label' }, svg).textContent = 'max ' + fixed(hi, 1) + ' ms';
}

function renderSession(s) {
  const id = byId('session-id');
  id.textContent = s.id;
  id.setAttribute('data-session', s.id);
  setText('session-note', s.imagining ? 'planning now' : 'idle ' + fixed(s.idleSeconds, 1) + ' s');
  setText('session-model', s.model + ' v' + s.version);
  setText('step', s.observations);
  setText('timestep', s.lastTimestep);
  setText('selector', s.selector);
  renderLatency(s.latencyMs, s.latest);
  const l = s.latest;
  if (!l) {
    for (const f of ['drop-ratio', 'tokens-kept', 'observed-cost', 'plan-kind']) setText(f, '–');
    setText('frame-legend', 'no answered observation yet');
    return;
  }
  setText('drop-ratio', fixed(l.dropRatio, 2) + (l.chosenByBudget ? ' (budget)' : ''));
  setText('tokens-kept', l.tokens.kept.length + ' / ' + l.tokens.total);
  setText('observed-cost', fixed(l.observedCost, 4));
  setText('plan-kind', l.plan.kind === 'ranking' ? 'ranking' : 'CEM x' + l.plan.cemIterations);
  renderFrame(l);
  renderCosts(l.plan);
}

function renderNoSession() {
  const id = byId('session-id');
  id.textContent = 'none';
  id.setAttribute('data-session', '');
  setText('session-note', 'no active session: start a robot streaming to this server');
  for (const f of ['session-model', 'step', 'timestep', 'selector', 'drop-ratio', 'tokens-kept', 'observed-cost',
                   'plan-kind', 'latency-p50', 'latency-p90', 'latency-p99', 'latency-last']) setText(f, '–');
  for (const f of ['frame', 'candidate-costs', 'latency-chart']) clear(byId(f));
  for (const f of ['frame-legend', 'costs-legend', 'latency-legend']) setText(f, '');
}

function setStatus(text, error) {
  const el = byId('status');
  el.textContent = text;
  el.className = error ? 'error' : '';
}

// One poll at a time; a click or a new key polls at once (the running poll, if any, reschedules).
let timer = null, polling = false;
function schedule(ms) { clearTimeout(timer); timer = setTimeout(poll, ms); }
async function poll() {
  if (polling) return;
  polling = true;
  try {
    const list = await fetchJson('/v1/view/sessions');
    byId('key-section').classList.remove('shown');
    const shown = view.chosen || (list.sessions.length ? list.sessions[0].id : '');
    renderModels(list.models);
    renderSessions(list, shown);
    if (!shown) renderNoSession();
    if (shown) {
      try {
        renderSession(await fetchJson('/v1/view/sessions/' + encodeURIComponent(shown)));
      } catch (e) {
        if (e.status !== 404) throw e;
        setText('session-note', e.message);
      }
    }
    setStatus('live, updated ' + new Date().toLocaleTimeString(), false);
  } catch (e) {
    if (e.status === 401 || e.status === 403) byId('key-section').classList.add('shown');
    setStatus(e.message, true);
  } finally {
    polling = false;
    schedule(500);
  }
}

byId('key-form').addEventListener('submit', (event) => {
  event.preventDefault();
  view.key = byId('key-input').value;
  byId('key-input').value = '';
  sessionStorage.setItem(KEY_ITEM, view.key);
  schedule(0);
});
poll();
</script>
</body>
</html>
)sparseplan_page";

}  // namespace

std::string_view WebViewPage() { return std::string_view(kPage, sizeof(kPage) - 1); }

}  // namespace sparseplan::server
