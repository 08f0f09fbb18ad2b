// The bus timeline: lanes per (wire, node), frames as bars, answer latency marks; wheel zooms
// around the pointer, drag pans, hover shows the decoded text; the view is kept in the address
// (`#t=FROM,TO`, ms) so a link can open a window of the run. Data: #run-data.
(function () {
  "use strict";
  var NS = "http://www.w3.org/2000/svg";
  var data = JSON.parse(document.getElementById("run-data").textContent);
  var svg = document.getElementById("timeline-svg");
  var tip = document.getElementById("tl-tip");
  var rangeEl = document.getElementById("tl-range");
  var win = document.getElementById("tl-window");
  var PALETTE = ["#4e79a7", "#f28e2b", "#59a14f", "#b07aa1", "#76b7b2", "#edc948", "#9c755f", "#ff9da7"];
  var LABEL = 150, ROW = 26, AXIS = 24, RIGHT = 10;
  var lanes = data.lanes, frames = data.frames, marks = data.marks;
  var full0 = data.t0, full1 = data.t1;
  var v0 = full0, v1 = full1;
  var nodeColour = {};
  var nodes = [];
  lanes.forEach(function (l) { if (!(l[1] in nodeColour)) { nodeColour[l[1]] = PALETTE[nodes.length % PALETTE.length]; nodes.push(l[1]); } });
  var height = AXIS + lanes.length * ROW + 6;
  svg.setAttribute("height", String(height));

  function el(name, attrs, parent) {
    var e = document.createElementNS(NS, name);
    for (var k in attrs) { e.setAttribute(k, attrs[k]); }
    if (parent) { parent.appendChild(e); }
    return e;
  }
  function width() { return svg.getBoundingClientRect().width || 1000; }
  function fmtMs(us, step) {
    var ms = us / 1000;
    var d = step >= 1000 ? 0 : step >= 100 ? 1 : step >= 10 ? 2 : 3;
    return ms.toFixed(d);
  }
  function niceStep(raw) {
    var mag = Math.pow(10, Math.floor(Math.log10(raw)));
    var m = [1, 2, 5, 10].find(function (k) { return k * mag >= raw; });
    return m * mag;
  }
  function render() {
    var W = width();
    var span = v1 - v0;
    var sx = (W - LABEL - RIGHT) / span;
    function X(t) { return LABEL + (t - v0) * sx; }
    while (svg.firstChild) { svg.removeChild(svg.firstChild); }
    svg.setAttribute("viewBox", "0 0 " + W + " " + height);
    lanes.forEach(function (l, k) {
      var y = AXIS + k * ROW;
      el("rect", { "class": "lane-bg" + (k % 2 ? " odd" : ""), x: 0, y: y, width: W, height: ROW }, svg);
      var t = el("text", { "class": "lane-label", x: 8, y: y + 12 }, svg);
      t.textContent = l[1];
      var w = el("text", { "class": "lane-wire", x: 8, y: y + 23 }, svg);
      w.textContent = l[0];
    });
    var step = niceStep(span / Math.max(2, (W - LABEL) / 110));
    for (var t = Math.ceil(v0 / step) * step; t <= v1; t += step) {
      var x = X(t);
      el("line", { "class": "gridline", x1: x, x2: x, y1: AXIS - 4, y2: height }, svg);
      var anchor = x > W - RIGHT - 30 ? "end" : x < LABEL + 30 ? "start" : "middle";
      var tx = el("text", { "class": "tick", x: x, y: 14, "text-anchor": anchor }, svg);
      tx.textContent = fmtMs(t, step) + " ms";
    }
    if (data.zero_us !== null && data.zero_us >= v0 && data.zero_us <= v1) {
      var zx = X(data.zero_us);
      el("line", { "class": "zero", x1: zx, x2: zx, y1: AXIS - 4, y2: height }, svg);
      var zl = el("text", { "class": "zero-label", x: zx + 3, y: height - 4 }, svg);
      zl.textContent = "scenario t=0";
    }
    var g = el("g", { "class": "frames" }, svg);
    for (var i = 0; i < frames.length; i++) {
      var f = frames[i];
      if (f[2] < v0 || f[1] > v1) { continue; }
      var x0 = Math.max(LABEL, X(f[1])), x1 = Math.min(W - RIGHT, X(f[2]));
      var w = Math.max(1, x1 - x0);
      var y = AXIS + f[0] * ROW + 3;
      var r = el("rect", { "class": "frame" + (f[3] ? " error" : ""), x: x0, y: y, width: w, height: ROW - 6,
        rx: 2, fill: nodeColour[lanes[f[0]][1]], "data-i": i }, g);
      var title = el("title", {}, r);
      title.textContent = describe(f);
      if (w > 46) {
        var lab = el("text", { "class": "flabel", x: x0 + 4, y: y + 14 }, g);
        var chars = Math.floor((w - 8) / 6.2);
        lab.textContent = f[4].length > chars ? f[4].slice(0, Math.max(0, chars - 1)) + "…" : f[4];
      }
    }
    var mg = el("g", { "class": "marks" }, svg);
    for (var j = 0; j < marks.length; j++) {
      var m = marks[j];
      if (m[2] < v0 || m[1] > v1) { continue; }
      var my = AXIS + m[0] * ROW + ROW / 2;
      var mx0 = X(m[1]), mx1 = X(m[2]);
      // Marks narrower than a pixel or two would only draw a line through the lane.
      if (mx1 - mx0 < 1.5) { continue; }
      var line = el("line", { "class": "mark", x1: mx0, x2: Math.max(mx1, mx0 + 1), y1: my, y2: my }, mg);
      el("title", {}, line).textContent = lanes[m[0]][1] + ": answer " + (m[2] - m[1]).toFixed(1) +
        " µs after the question's end (wire, " + data.clock + ")";
      if (mx1 - mx0 > 6) {
        el("line", { "class": "mark", x1: mx0, x2: mx0, y1: my - 4, y2: my + 4 }, mg);
        el("line", { "class": "mark", x1: mx1, x2: mx1, y1: my - 4, y2: my + 4 }, mg);
      }
    }
    rangeEl.textContent = (v0 / 1000).toFixed(3) + " – " + (v1 / 1000).toFixed(3) + " ms (" + data.clock + "), " +
      frames.length + " frames";
    var fs = full1 - full0;
    win.style.left = ((v0 - full0) / fs * 100) + "%";
    win.style.width = ((v1 - v0) / fs * 100) + "%";
  }
  function describe(f) {
    return lanes[f[0]][1] + " on " + lanes[f[0]][0] + (f[3] ? " (decode error)" : "") + "\n" + f[4] + "\n" +
      (f[1] / 1000).toFixed(3) + "–" + (f[2] / 1000).toFixed(3) + " ms, " + (f[2] - f[1]).toFixed(1) + " µs on the wire";
  }
  function setView(a, b) {
    var minSpan = 2, fs = full1 - full0;
    if (b - a < minSpan) { var c = (a + b) / 2; a = c - minSpan / 2; b = c + minSpan / 2; }
    if (b - a > fs) { a = full0; b = full1; }
    if (a < full0) { b += full0 - a; a = full0; }
    if (b > full1) { a -= b - full1; b = full1; }
    v0 = a; v1 = b;
    render();
    try {
      history.replaceState(null, "", "#t=" + (v0 / 1000).toFixed(3) + "," + (v1 / 1000).toFixed(3));
    } catch (e) { /* a page that cannot keep its view in its address still works */ }
  }
  function zoom(factor, at) {
    if (at === undefined) { at = (v0 + v1) / 2; }
    setView(at - (at - v0) * factor, at + (v1 - at) * factor);
  }
  function timeAt(clientX) {
    var box = svg.getBoundingClientRect();
    var x = clientX - box.left;
    return v0 + (x - LABEL) / (box.width - LABEL - RIGHT) * (v1 - v0);
  }
  svg.addEventListener("wheel", function (e) {
    e.preventDefault();
    zoom(e.deltaY > 0 ? 1.25 : 0.8, timeAt(e.clientX));
  }, { passive: false });
  var drag = null;
  svg.addEventListener("mousedown", function (e) { drag = { x: e.clientX, v0: v0, v1: v1 }; svg.classList.add("dragging"); });
  window.addEventListener("mouseup", function () { drag = null; svg.classList.remove("dragging"); });
  window.addEventListener("mousemove", function (e) {
    if (!drag) { return; }
    var box = svg.getBoundingClientRect();
    var dt = (e.clientX - drag.x) / (box.width - LABEL - RIGHT) * (drag.v1 - drag.v0);
    setView(drag.v0 - dt, drag.v1 - dt);
  });
  svg.addEventListener("dblclick", function (e) { zoom(0.33, timeAt(e.clientX)); });
  svg.addEventListener("mousemove", function (e) {
    var i = e.target.getAttribute && e.target.getAttribute("data-i");
    if (i === null || i === undefined || drag) { tip.hidden = true; return; }
    tip.textContent = describe(frames[Number(i)]);
    var box = svg.parentNode.getBoundingClientRect();
    tip.style.left = Math.min(e.clientX - box.left + 12, box.width - 360) + "px";
    tip.style.top = (e.clientY - box.top + 14) + "px";
    tip.hidden = false;
  });
  svg.addEventListener("mouseleave", function () { tip.hidden = true; });
  document.getElementById("tl-fit").addEventListener("click", function () { setView(full0, full1); });
  document.getElementById("tl-in").addEventListener("click", function () { zoom(0.5); });
  document.getElementById("tl-out").addEventListener("click", function () { zoom(2); });
  var jump = document.getElementById("tl-jump");
  data.marks_of_interest.forEach(function (m, k) {
    var o = document.createElement("option");
    o.value = String(k);
    o.textContent = m[0];
    jump.appendChild(o);
  });
  jump.addEventListener("change", function () {
    if (jump.value === "") { return; }
    var m = data.marks_of_interest[Number(jump.value)];
    var pad = Math.max(2000, (m[2] - m[1]) * 2);
    setView(m[1] - pad, m[2] + pad);
  });
  window.addEventListener("resize", render);
  // `report.html#t=5.0,5.4`: open the timeline on that window (ms, virtual clock).
  var m = /(?:^#|&)t=(-?[\d.]+),(-?[\d.]+)/.exec(location.hash);
  if (m && Number(m[2]) > Number(m[1])) {
    setView(Number(m[1]) * 1000, Number(m[2]) * 1000);
  } else {
    render();
  }

  // Log filter.
  var filter = document.getElementById("log-filter");
  if (filter) {
    filter.addEventListener("input", function () {
      var q = filter.value.toLowerCase();
      document.querySelectorAll("details.log .ln").forEach(function (l) {
        l.classList.toggle("hidden", q !== "" && l.textContent.toLowerCase().indexOf(q) < 0);
      });
    });
  }
  document.documentElement.setAttribute("data-rendered", "ok");
})();
