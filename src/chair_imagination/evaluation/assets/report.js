/* Sorting, the detail panel and a self-check: images that did not load are reported on the
   page and as data attributes of <body>: data-images-total / -loaded / -failed, data-rows. */
(function () {
  'use strict';
  var data = JSON.parse(document.getElementById('objects-data').textContent);
  var table = document.getElementById('objects');
  var tbody = table.tBodies[0];
  var panel = document.getElementById('detail');
  var sortCol = -1, sortDir = 1;

  function sortKey(tr, col, type) {
    var v = tr.cells[col].getAttribute('data-v');
    if (type === 'str') return v.toLowerCase();
    return v === '' ? null : parseFloat(v);
  }
  function sortBy(th) {
    var col = th.cellIndex, type = th.getAttribute('data-type');
    sortDir = (sortCol === col) ? -sortDir : 1;
    sortCol = col;
    var rows = Array.prototype.slice.call(tbody.rows);
    rows.sort(function (a, b) {
      var ka = sortKey(a, col, type), kb = sortKey(b, col, type);
      if (ka === null || kb === null) {            // missing values last, either direction
        if (ka !== kb) return ka === null ? 1 : -1;
      } else if (ka < kb) { return -sortDir; } else if (ka > kb) { return sortDir; }
      return a.getAttribute('data-i') - b.getAttribute('data-i');  // stable: default order
    });
    rows.forEach(function (r) { tbody.appendChild(r); });
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (c) { c.classList.remove('asc', 'desc'); });
    th.classList.add(sortDir > 0 ? 'asc' : 'desc');
    table.setAttribute('data-sorted', col + ':' + (sortDir > 0 ? 'asc' : 'desc'));
  }
  table.tHead.addEventListener('click', function (e) {
    var th = e.target.closest('th');
    if (th && th.getAttribute('data-type')) sortBy(th);
  });

  function el(tag, text, cls) {
    var e = document.createElement(tag);
    if (text !== undefined && text !== null) e.textContent = String(text);
    if (cls) e.className = cls;
    return e;
  }
  function fmt(x, digits) {
    if (x === null || x === undefined) return '–';
    if (typeof x === 'number') return digits === 0 ? String(x) : String(Number(x.toPrecision(digits || 3)));
    return String(x);
  }
  function show(i) {
    var o = data[i];
    if (!o) return;
    Array.prototype.forEach.call(tbody.rows, function (r) {
      r.classList.toggle('selected', +r.getAttribute('data-i') === i);
    });
    panel.innerHTML = '';
    var close = el('button', 'close ×', 'close');
    close.addEventListener('click', hide);
    panel.appendChild(close);
    panel.appendChild(el('h3', o.file));
    var dl = el('dl');
    function row(k, v) { dl.appendChild(el('dt', k)); dl.appendChild(el('dd', v)); }
    row('label', o.label); row('category', o.category || '–'); row('verdict', o.verdict + ' (' + o.status + ')');
    row('S', fmt(o.S)); row('N', fmt(o.N, 0)); row('candidate pose', fmt(o.candidate, 0));
    if (o.best_trial) {
      var b = o.best_trial;
      row('best trial', 'pose ' + b.pose_index + ', yaw ' + fmt(b.yaw_rad * 180 / Math.PI) + '°, J ' + fmt(b.J) +
          ', L ' + fmt(b.L) + ', H ' + fmt(b.H_m) + ' m, ' + b.end + ' after ' + b.steps + ' steps');
    }
    if (o.up) row('up (mesh frame)', o.up.map(function (v) { return fmt(v); }).join(', '));
    if (o.up_true) row('up (truth)', o.up_true.map(function (v) { return fmt(v); }).join(', '));
    if (o.pose_error_deg !== null && o.pose_error_deg !== undefined) row('pose error', fmt(o.pose_error_deg) + '°');
    if (o.hull_fidelity) {
      var hf = o.hull_fidelity;
      row('hull fill', fmt(100 * hf.filled_share) + ' % of the footprint (' + fmt(hf.filled_m2) + ' m²; ' +
          fmt(100 * hf.filled_share_before) + ' % before refinement, ' + hf.n_split + ' hulls split)');
    }
    if (o.seat_kind) {
      var kinds = {back: 'a chair (sitting with a back)', backless: 'a backless seat (holds a perching body)', none: 'none found'};
      row('seat kind', (kinds[o.seat_kind] || o.seat_kind) + (o.seat_kind_true ? ' (label: ' + o.seat_kind_true + ')' : ''));
    }
    (o.seats || []).forEach(function (s, k) {
      var p = s.point_m.world, f = s.facing.world;
      row('seat ' + (k + 1), 'at (' + [p[0], p[1], p[2]].map(function (v) { return fmt(v); }).join(', ') + ') m, facing (' +
          fmt(f[0]) + ', ' + fmt(f[1]) + '), ' + fmt(s.seat_width_m) + ' m wide, ' + fmt(s.seat_depth_m) + ' m deep, ' +
          (s.has_back ? 'with' : 'no') + ' back, ' + s.n_sittings + ' sittings');
    });
    row('time', fmt(o.time_s) + ' s');
    row('path', o.path || o.file);
    panel.appendChild(dl);
    if (o.error) panel.appendChild(el('pre', o.error + (o.error_detail ? '\n' + o.error_detail : '')));
    if (o.render_error) panel.appendChild(el('pre', 'render failed: ' + o.render_error));
    (o.warnings || []).forEach(function (w) { panel.appendChild(el('p', 'warning: ' + w, 'note')); });
    if (!o.renders.length && !o.render_error) panel.appendChild(el('p', 'no renders (evaluate renders the misclassified objects; --render all renders every object)', 'note'));
    o.renders.forEach(function (url) {
      var fig = el('figure'), name = decodeURIComponent(url.split('/').pop());
      var media;
      if (/\.(mp4|webm)$/i.test(url)) {
        media = el('video'); media.controls = true; media.loop = true; media.muted = true;
      } else {
        media = el('img'); media.alt = name;
      }
      media.src = url;
      var a = el('a'); a.href = url; a.target = '_blank'; a.appendChild(media);
      fig.appendChild(a); fig.appendChild(el('figcaption', name));
      panel.appendChild(fig);
    });
    if (o.stable_poses.length) {
      var t = el('table'), h = t.insertRow();
      ['#', 'status', 'N', 'mean H m', 'S', 'top m', 'drops'].forEach(function (s) { h.appendChild(el('th', s)); });
      o.stable_poses.forEach(function (p) {
        var r = t.insertRow();
        [p.i + (p.i === o.candidate ? ' ★' : ''), p.status, p.N === null ? '–' : p.N + '/' + p.n, fmt(p.H, 2),
         fmt(p.S), fmt(p.top, 2), fmt(p.drops, 0)].forEach(function (s) { r.insertCell().textContent = s; });
      });
      panel.appendChild(el('h4', 'stable poses')); panel.appendChild(t);
    }
    panel.hidden = false;
    panel.setAttribute('data-file', o.file);
    checkImages(panel, panel);
    if (history.replaceState) history.replaceState(null, '', '#obj=' + encodeURIComponent(o.file));
  }
  function hide() {
    panel.hidden = true;
    Array.prototype.forEach.call(tbody.rows, function (r) { r.classList.remove('selected'); });
    if (history.replaceState) history.replaceState(null, '', location.pathname + location.search);
  }
  tbody.addEventListener('click', function (e) {
    var tr = e.target.closest('tr');
    if (tr && !e.target.closest('a')) show(+tr.getAttribute('data-i'));
  });
  tbody.addEventListener('keydown', function (e) {
    var tr = e.target.closest('tr');
    if (tr && (e.key === 'Enter' || e.key === ' ')) { e.preventDefault(); show(+tr.getAttribute('data-i')); }
  });
  document.addEventListener('keydown', function (e) { if (e.key === 'Escape' && !panel.hidden) hide(); });

  // Self-check: count images that loaded (naturalWidth > 0) once they have all settled.
  function checkImages(root, target) {
    var imgs = Array.prototype.slice.call(root.querySelectorAll('img'));
    target.setAttribute('data-images-state', 'pending');
    return Promise.all(imgs.map(function (img) {
      return img.complete ? null : new Promise(function (ok) {
        img.addEventListener('load', ok); img.addEventListener('error', ok);
      });
    })).then(function () {
      var good = imgs.filter(function (img) { return img.naturalWidth > 0; });
      target.setAttribute('data-images-total', imgs.length);
      target.setAttribute('data-images-loaded', good.length);
      target.setAttribute('data-images-failed', imgs.length - good.length);
      target.setAttribute('data-images-state', 'done');
      return imgs.filter(function (img) { return img.naturalWidth === 0; });
    });
  }
  document.body.setAttribute('data-rows', tbody.rows.length);
  var m = /^#obj=(.*)$/.exec(location.hash);
  if (m) {
    var want = decodeURIComponent(m[1]);
    for (var i = 0; i < data.length; i++) if (data[i].file === want) {
      show(i);
      var tr = tbody.querySelector('tr[data-i="' + i + '"]');
      if (tr && tr.scrollIntoView) tr.scrollIntoView({block: 'center'});
      break;
    }
  }
  window.addEventListener('load', function () {
    checkImages(document, document.body).then(function (bad) {
      var eager = bad.filter(function (img) { return img.loading !== 'lazy'; });
      if (eager.length) {
        var n = document.getElementById('notice');
        n.textContent = eager.length + ' image(s) did not load (moved or missing files?), e.g. ' +
          eager[0].getAttribute('src');
        n.style.display = 'block';
      }
    });
  });
})();
