#pragma once
// The status page: one self-contained HTML document (inline CSS and JS, no
// external resource, so it works on a cell PC without internet). It polls
// /status.json twice a second and reloads /frame.jpg?annotated=1 as soon as
// the previous image has arrived (at most ~4 a second; the server encodes at
// most http.frame_rate_hz anyway).
namespace sphered::http_page {

inline constexpr const char* kIndexHtml = R"HTML(<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>sphered status</title>
<style>
body{font:14px/1.35 system-ui,sans-serif;margin:0;background:#15181c;color:#e4e6e8}
header{padding:8px 14px;background:#23272d;display:flex;gap:18px;align-items:baseline;flex-wrap:wrap}
header h1{font-size:18px;margin:0}
#statusline{font-family:monospace}
.bad{color:#ff7ad9}.ok{color:#79e05a}.muted{color:#8d949c}
main{display:grid;grid-template-columns:minmax(320px,3fr) minmax(300px,2fr);gap:12px;padding:12px}
@media(max-width:900px){main{grid-template-columns:1fr}}
section{background:#1d2126;border-radius:6px;padding:8px 10px}
h2{font-size:14px;margin:2px 0 6px;color:#aab2bb;text-transform:uppercase;letter-spacing:.05em}
img#frame{width:100%;height:auto;background:#000;display:block;min-height:120px}
table{border-collapse:collapse;width:100%;font-family:monospace;font-size:13px}
td,th{padding:2px 6px;border-bottom:1px solid #2c3238;text-align:right}
td:first-child,th:first-child,td.l,th.l{text-align:left}
dl{display:grid;grid-template-columns:auto 1fr;gap:1px 10px;margin:0;font-family:monospace;font-size:13px}
dt{color:#8d949c}dd{margin:0}
ul{margin:0;padding-left:18px;font-family:monospace;font-size:12px}
</style></head>
<body>
<header><h1>sphered</h1><span id="version" class="muted"></span><span id="statusline">waiting for /status.json ...</span></header>
<main>
<div>
<section><h2>Latest frame (annotated)</h2><img id="frame" alt="latest annotated frame"></section>
<section><h2>Spheres</h2><table><thead><tr><th>id</th><th>x mm</th><th>y mm</th><th>z mm</th><th>&sigma; mm</th><th class="l">valid / reason</th></tr></thead><tbody id="spheres"></tbody></table></section>
</div>
<div>
<section><h2>Counters</h2><dl id="counters"></dl></section>
<section><h2>Camera</h2><dl id="camera"></dl></section>
<section><h2>Modbus</h2><dl id="modbus"></dl></section>
<section><h2>Last errors</h2><ul id="errors"></ul></section>
<section><h2>Configuration</h2><dl id="config"></dl></section>
</div>
</main>
<script>
"use strict";
const $ = id => document.getElementById(id);
function esc(s){return String(s).replace(/[&<>"]/g,c=>({"&":"&amp;","<":"&lt;",">":"&gt;","\"":"&quot;"}[c]));}
function f(v,d){return (v===null||v===undefined||Number.isNaN(v))?"n/a":Number(v).toFixed(d);}
function dl(el,obj){el.innerHTML=Object.entries(obj).map(([k,v])=>"<dt>"+esc(k)+"</dt><dd>"+esc(v)+"</dd>").join("");}
function when(ms){return ms?new Date(ms).toISOString().replace("T"," ").replace("Z",""):"n/a";}
function render(s){
  $("version").textContent="version "+s.version;
  const r=s.result;
  const err=s.error.code!=="none";
  $("statusline").className=err?"bad":"ok";
  $("statusline").textContent=(r?r.status_line:"no result yet")+" | "+f(s.fps,1)+" fps | error: "+s.error.code+(s.error.text?" ("+s.error.text+")":"");
  const rows=(r?r.spheres:[]).map(p=>"<tr class=\""+(p.valid?"ok":"bad")+"\"><td>"+p.id+"</td><td>"+f(p.x_mm,3)+"</td><td>"+f(p.y_mm,3)+"</td><td>"+f(p.z_mm,3)+"</td><td>"+f(p.sigma_mm,4)+"</td><td class=\"l\">"+(p.valid?"valid":"invalid: "+esc(p.reason))+"</td></tr>");
  $("spheres").innerHTML=rows.length?rows.join(""):"<tr><td colspan=6 class=\"l muted\">no sphere</td></tr>";
  const c=s.counters;
  dl($("counters"),{"frames received":c.frames_received,"measured":c.frames_measured,"dropped":c.frames_dropped,
    "incomplete":c.frames_incomplete,"corrupt":c.frames_corrupt,"camera errors":c.camera_errors,"reconnects":c.reconnects,
    "processing ms (last/mean/max)":f(s.processing_ms.last,2)+" / "+f(s.processing_ms.mean,2)+" / "+f(s.processing_ms.max,2),
    "latency ms (last/max)":f(s.latency_ms.last,2)+" / "+f(s.latency_ms.max,2),"result seq":r?r.seq:0});
  const cam=s.camera,kinds=Object.entries(cam.errors_by_kind).map(([k,n])=>k+": "+n).join(", ");
  dl($("camera"),{"state":cam.ok?"ok":"NOT OK","source":cam.description,"last error":cam.last_error||"none","errors by kind":kinds||"none"});
  const m=s.modbus,byfc=Object.entries(m.requests_by_function||{}).map(([k,n])=>k+": "+n).join(", "),
    exfc=Object.entries(m.exceptions_by_function||{}).flatMap(([k,e])=>Object.entries(e).map(([x,n])=>k+"/"+x+": "+n)).join(", ");
  dl($("modbus"),m.enabled?{"listening":m.listen+":"+m.port,"clients connected":m.clients_now,"requests":m.requests,
    "exceptions":m.exceptions,"requests by function":byfc||"none","exceptions (function/code)":exfc||"none",
    "connections refused":m.connections_refused,"last request":m.last_request_unix_ms?when(m.last_request_unix_ms):"n/a"}:{"state":"disabled (modbus.enabled: false)"});
  $("errors").innerHTML=s.last_errors.length?s.last_errors.map(e=>"<li>"+esc(when(e.unix_ms))+" frame "+e.frame+": "+esc(e.text)+"</li>").join(""):"<li class=\"muted\">none</li>";
  dl($("config"),s.config);
}
async function poll(){
  try{const r=await fetch("/status.json",{cache:"no-store"});if(r.ok)render(await r.json());}
  catch(e){$("statusline").className="bad";$("statusline").textContent="status page unreachable: "+e;}
  setTimeout(poll,500);
}
const img=$("frame");
function next(){setTimeout(()=>{img.src="/frame.jpg?annotated=1&t="+Date.now();},250);}
img.onload=next;img.onerror=()=>setTimeout(next,1000);
img.src="/frame.jpg?annotated=1&t="+Date.now();
poll();
</script>
</body></html>
)HTML";

}  // namespace sphered::http_page
