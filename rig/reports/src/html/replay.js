// The match replay: the slider moves the robot and the opponents to the time it shows (the
// last pose at or before it) and marks the action lines already logged. Data: #match-data.
(function () {
  var el = document.getElementById("match-data");
  if (!el) return;
  var data = JSON.parse(el.textContent);
  var slider = document.getElementById("rp-time");
  var label = document.getElementById("rp-t");
  var rows = document.querySelectorAll(".rp-actions tbody tr");
  function at(track, t) {
    var lo = 0, hi = track.length - 1, found = null;
    while (lo <= hi) {
      var mid = (lo + hi) >> 1;
      if (track[mid][0] <= t) { found = track[mid]; lo = mid + 1; } else { hi = mid - 1; }
    }
    return found;
  }
  function place(id, p) {
    var c = document.getElementById(id);
    if (!c) return;
    c.setAttribute("cx", p ? p[1] : -1000);
    c.setAttribute("cy", p ? p[2] : -1000);
  }
  function show() {
    var t = Number(slider.value);
    label.textContent = (t / 1000).toFixed(2) + " s";
    place("rp-robot", at(data.robot, t));
    data.opponents.forEach(function (track, k) { place("rp-opp-" + k, at(track, t)); });
    rows.forEach(function (r) { r.classList.toggle("past", Number(r.dataset.t) <= t); });
  }
  slider.addEventListener("input", show);
  show();
})();
