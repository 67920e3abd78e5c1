// dotpuzzle's page: a photo and options in, previews and PDFs out. No framework, no network
// but this server. Coordinates sent to the server are the photo's own pixels (after its EXIF
// orientation, which the browser applies when it shows the photo too).
"use strict";

const $ = (id) => document.getElementById(id);
const state = {
  file: null, url: null, w: 0, h: 0,         // the photo and its size in pixels
  box: null, start: null, end: null,         // [x0, y0, x1, y1], [x, y], [x, y]
  outline: null,                             // the found subject's outline, an SVG path
  timer: null, ctrl: null, busy: false, ready: false,
  picking: 0, previewed: null, large: 0, largeUrl: null,
  options: null, bookFiles: [],
};
const FIELD_ERRORS = {
  photo: "err-photo", difficulty: "err-difficulty", dots: "err-dots", level: "err-level",
  levels: "err-levels", template: "err-template", page: "err-page",
  orientation: "err-orientation", title: "err-title", subject: "err-subject",
  start: "err-start", end: "err-end", jumps: "err-jumps", seed: "err-seed",
};
const MAX_UPLOAD_DEFAULT = 25 * 1024 * 1024;
const LARGE_DPI = 200;                       // the enlarged page: every number reads
// the fields that change only the layout: the subject's outline is asked without them
const LAYOUT_FIELDS = ["difficulty", "dots", "level", "levels", "template", "page",
  "orientation", "title", "start", "end", "seed", "jumps", "subject"];

// ---- errors and status ---------------------------------------------------------------
function clearErrors() {
  for (const el of document.querySelectorAll(".error")) el.textContent = "";
  for (const el of document.querySelectorAll("[aria-invalid]")) el.removeAttribute("aria-invalid");
}

function showError(message, field) {
  const id = FIELD_ERRORS[field] || "err-general";
  const el = $(id);
  el.textContent = message;
  const input = field && $(field === "subject" ? "box-field" : field);
  if (input) input.setAttribute("aria-invalid", "true");
  const fold = (input || el).closest("details");      // a folded field is unfolded
  if (fold) fold.open = true;
  if (field === "dots") showDots(true);
}

function setStatus(text) { $("status").textContent = text; }

function setBusy(on) {
  state.busy = on;
  $("spinner").hidden = !on;
  $("previews").setAttribute("aria-busy", on ? "true" : "false");
  $("previews").classList.toggle("working", on);
}

async function errorOf(res) {
  try {
    const body = await res.json();
    return { message: body.error || res.statusText, field: body.field };
  } catch (e) {
    return { message: `The server answered ${res.status} ${res.statusText}.` };
  }
}

// ---- the form ------------------------------------------------------------------------
function showDots(on) {
  $("dots-field").hidden = !on;
  if (on) $("difficulty").value = "dots";
}

function fmt(v) { return String(Math.round(v)); }

function fields() {
  const f = {};
  const diff = $("difficulty").value;
  if (diff === "dots") f.dots = $("dots").value.trim();
  else if (diff) f.difficulty = diff;
  for (const name of ["level", "template", "page", "orientation", "jumps"]) {
    if ($(name).value) f[name] = $(name).value;
  }
  if ($("title").value.trim()) f.title = $("title").value.trim();
  if ($("seed").value.trim() && $("seed").value.trim() !== "0") f.seed = $("seed").value.trim();
  if ($("levels").value.trim() && $("levels").value.trim() !== "3") f.levels = $("levels").value.trim();
  const mode = $("subject-mode").value;
  if (mode === "all") f.subject = "all";
  else if (mode === "box") f.subject = $("box-field").value.trim() || "auto";
  if ($("start").value.trim() || $("end").value.trim()) {
    f.start = $("start").value.trim();
    f.end = $("end").value.trim();
  }
  return f;
}

function formData(extra, base, file) {
  const fd = new FormData();
  for (const [k, v] of Object.entries(Object.assign({}, base || fields(), extra || {}))) fd.append(k, v);
  file = file || state.file;
  fd.append("photo", file, file.name);
  return fd;
}

// ---- previews ------------------------------------------------------------------------
function schedule(delay) {
  if (!state.file) return;
  clearTimeout(state.timer);
  state.timer = setTimeout(preview, delay === undefined ? 350 : delay);
}

async function preview() {
  if (state.ctrl) state.ctrl.abort();
  const ctrl = new AbortController();
  state.ctrl = ctrl;
  clearErrors();
  setBusy(true);
  setStatus("Making the puzzle…");
  const t0 = performance.now();
  const asked = fields();
  try {
    const res = await fetch("/api/preview", { method: "POST", body: formData(null, asked), signal: ctrl.signal });
    if (res.status === 503) {
      const wait = parseInt(res.headers.get("Retry-After") || "3", 10);
      const err = await errorOf(res);
      setStatus(`${err.message} Trying again in ${wait} s…`);
      state.timer = setTimeout(preview, wait * 1000);
      return;
    }
    if (!res.ok) {
      const err = await errorOf(res);
      showError(err.message, err.field);
      setStatus("No puzzle yet: see the message in red.");
      setReady(false);
      return;
    }
    const out = await res.json();
    state.previewed = asked;                  // what the enlarged view shows
    showPreview(out, (performance.now() - t0) / 1000);
  } catch (e) {
    if (e.name === "AbortError") return;
    showError("The server cannot be reached. Is dotpuzzle serve still running?");
    setStatus("");
  } finally {
    if (state.ctrl === ctrl) { state.ctrl = null; setBusy(false); }
  }
}

function showPreview(out, seconds) {
  const ws = $("pv-worksheet"), key = $("pv-key");
  ws.src = out.worksheet; key.src = out.key;
  ws.hidden = false; key.hidden = false;
  if (out.source && (out.source.width !== state.w || out.source.height !== state.h)) {
    setSize(out.source.width, out.source.height);
  }
  drawMarks();
  let text = `${out.dots} dots at detail level ${out.level}, made in ${seconds.toFixed(1)} s.`;
  if (out.subject && out.subject.fallback) {
    const why = out.subject.reason || "no clear subject was found";
    text += ` ${why.charAt(0).toUpperCase()}${why.slice(1)}, so the whole photo's most significant contours are drawn instead:` +
      " drag a box around the subject to say where it is.";
  }
  if (out.engine_takes && !out.engine_takes.subject && ($("subject-mode").value === "box")) {
    text += " (This version draws the whole photo; the box will be used by a later one.)";
  }
  setStatus(text);
  $("pv-worksheet").dataset.dots = String(out.dots);
  setReady(true);
}

function setReady(on) {
  state.ready = on;
  for (const id of ["download", "download-set", "open-worksheet", "open-key"]) $(id).disabled = !on;
}

// ---- the photo -----------------------------------------------------------------------
// A photo the browser can show is shown at once; one the server then refuses (damaged, a
// decompression bomb) gives way to the photo before it, its marks and previews as they were,
// with the reason said next to the field. One the browser cannot show (TIFF) waits for the
// server's word.
async function pickPhoto(file) {
  if (!file) return;
  clearErrors();
  const cap = (state.options && state.options.max_upload) || MAX_UPLOAD_DEFAULT;
  if (file.size > cap) {
    showError(`${file.name}: larger than ${Math.round(cap / 1048576)} MB; choose a smaller photo.`, "photo");
    $("photo").value = "";
    return;
  }
  const seq = ++state.picking;
  const url = URL.createObjectURL(file);
  const shows = await decodes(url);
  if (seq !== state.picking) { URL.revokeObjectURL(url); return; }   // another was picked
  const before = snapshot();
  if (shows) takePhoto(file, url, true, null);
  setStatus("Reading the photo…");
  const found = await askSubject(file);
  if (seq !== state.picking) return;
  if (found.refused || (!shows && !found.out)) {
    restore(before);
    URL.revokeObjectURL(url);
    showError(found.refused ? found.message
      : `${file.name}: this file cannot be shown as a photo; choose a JPEG, PNG or WebP photo.`, "photo");
    $("photo").value = "";
    setStatus(state.file ? `The photo is still ${state.file.name}.` : "Choose a photo to see its puzzle here.");
    return;
  }
  if (!shows) takePhoto(file, url, false, found.out);
  if (before.url && before.url !== url) URL.revokeObjectURL(before.url);
  state.outline = found.out && found.out.outline ? found.out.outline : null;
  drawMarks();
  schedule(0);            // after the subject: the preview's job reuses the mask found
}

// What the photo area shows, to put back when a new photo is refused.
function snapshot() {
  const ids = ["box-field", "start", "end", "subject-mode"];
  return {
    state: { file: state.file, url: state.url, w: state.w, h: state.h, box: state.box,
      start: state.start, end: state.end, outline: state.outline, ready: state.ready },
    values: Object.fromEntries(ids.map((id) => [id, $(id).value])),
    src: $("shown").getAttribute("src"), canvas: $("canvas").hidden, noShow: $("no-show").hidden,
    stage: $("stage").hidden, label: $("drop").querySelector("strong").textContent,
    hasPhoto: $("drop").classList.contains("has-photo"),
  };
}

function restore(snap) {
  Object.assign(state, snap.state);
  for (const [id, v] of Object.entries(snap.values)) $(id).value = v;
  const img = $("shown");
  img.onload = null;
  if (snap.src) img.src = snap.src; else img.removeAttribute("src");
  $("canvas").hidden = snap.canvas; $("no-show").hidden = snap.noShow; $("stage").hidden = snap.stage;
  $("drop").querySelector("strong").textContent = snap.label;
  $("drop").classList.toggle("has-photo", snap.hasPhoto);
  if (state.w) $("overlay").setAttribute("viewBox", `0 0 ${state.w} ${state.h}`);
  setReady(snap.state.ready);
  drawMarks();
}

function decodes(url) {
  return new Promise((resolve) => {
    const probe = new Image();
    probe.onload = () => resolve(probe.naturalWidth > 0);
    probe.onerror = () => resolve(false);
    probe.src = url;
  });
}

// The subject found on the photo and its outline, asked once per photo; {refused} when the
// server cannot use the photo, {} when it cannot say now (busy, away): the preview will.
async function askSubject(file) {
  const base = {};
  for (const [k, v] of Object.entries(fields())) if (!LAYOUT_FIELDS.includes(k)) base[k] = v;
  try {
    const res = await fetch("/api/subject", { method: "POST", body: formData(null, base, file) });
    if (res.ok) return { out: await res.json() };
    const err = await errorOf(res);
    return err.field === "photo" || res.status === 413 ? { refused: true, message: err.message } : {};
  } catch (e) {
    return {};
  }
}

function takePhoto(file, url, shows, subject) {
  state.file = file;
  state.box = state.start = state.end = null;
  state.w = state.h = 0;
  state.outline = null;
  $("box-field").value = $("start").value = $("end").value = "";
  if ($("subject-mode").value === "box") $("subject-mode").value = "";
  state.url = url;
  const img = $("shown");
  $("canvas").hidden = !shows;
  $("no-show").hidden = shows;
  if (shows) {
    img.onload = () => { setSize(img.naturalWidth, img.naturalHeight); };
    img.src = url;
  } else {
    img.removeAttribute("src");
    if (subject) setSize(subject.source.width, subject.source.height);
  }
  $("stage").hidden = false;
  $("drop").classList.add("has-photo");
  $("drop").querySelector("strong").textContent = `${file.name}: choose another photo`;
  setReady(false);
  drawMarks();
}

function setSize(w, h) {
  const sx = state.w ? w / state.w : 1, sy = state.h ? h / state.h : 1;
  if (state.w && (sx !== 1 || sy !== 1)) {
    if (state.box) state.box = [state.box[0] * sx, state.box[1] * sy, state.box[2] * sx, state.box[3] * sy];
    if (state.start) state.start = [state.start[0] * sx, state.start[1] * sy];
    if (state.end) state.end = [state.end[0] * sx, state.end[1] * sy];
  }
  state.w = w; state.h = h;
  $("overlay").setAttribute("viewBox", `0 0 ${w} ${h}`);
  drawMarks();
}

function toPhoto(ev) {
  const r = $("overlay").getBoundingClientRect();
  const x = Math.min(Math.max((ev.clientX - r.left) / r.width, 0), 1) * (state.w - 1);
  const y = Math.min(Math.max((ev.clientY - r.top) / r.height, 0), 1) * (state.h - 1);
  return [Math.round(x), Math.round(y)];
}

// SVG elements have no .hidden property: the attribute itself is toggled
function show(el, on) { el.toggleAttribute("hidden", !on); }

function setRect(el, b) {
  show(el, !!b);
  if (!b) return;
  el.setAttribute("x", Math.min(b[0], b[2])); el.setAttribute("y", Math.min(b[1], b[3]));
  el.setAttribute("width", Math.abs(b[2] - b[0])); el.setAttribute("height", Math.abs(b[3] - b[1]));
}

// The found subject's outline shows while dotpuzzle finds the subject itself; a box drawn
// (or the whole photo chosen) replaces it.
function showsFound() {
  return !!state.outline && !state.box && $("subject-mode").value === "";
}

function drawMarks() {
  const k = Math.max(state.w, state.h) / 500 || 1;     // marks keep their size on screen
  setRect($("box"), state.box);
  const found = $("found");
  show(found, showsFound());
  if (state.outline) found.setAttribute("d", state.outline);
  show($("legend-found"), showsFound());
  for (const el of [$("box"), $("found")]) el.style.strokeWidth = String(3 * k);
  const s = $("start-mark"), e = $("end-mark");
  show(s, !!state.start); show(e, !!state.end);
  if (state.start) { s.setAttribute("cx", state.start[0]); s.setAttribute("cy", state.start[1]); s.setAttribute("r", 8 * k); }
  if (state.end) {
    e.setAttribute("x", state.end[0] - 8 * k); e.setAttribute("y", state.end[1] - 8 * k);
    e.setAttribute("width", 16 * k); e.setAttribute("height", 16 * k);
  }
  for (const el of [s, e]) el.style.strokeWidth = String(3 * k);
}

function syncFields() {
  $("box-field").value = state.box ? state.box.map(fmt).join(",") : "";
  $("start").value = state.start ? state.start.map(fmt).join(",") : "";
  $("end").value = state.end ? state.end.map(fmt).join(",") : "";
}

function mode() { return document.querySelector("input[name=mode]:checked").value; }

function wireCanvas() {
  const svg = $("overlay");
  let drag = null;
  svg.addEventListener("pointerdown", (ev) => {
    if (!state.w) return;
    ev.preventDefault();
    const p = toPhoto(ev);
    if (mode() === "subject") {
      drag = p;
      svg.setPointerCapture(ev.pointerId);
      state.box = [p[0], p[1], p[0], p[1]];
      drawMarks();
      return;
    }
    state[mode()] = p;
    if (mode() === "start" && !state.end) document.querySelector("input[value=end]").checked = true;
    syncFields(); drawMarks();
    if (state.start && state.end) schedule();
  });
  svg.addEventListener("pointermove", (ev) => {
    if (!drag) return;
    const p = toPhoto(ev);
    state.box = [drag[0], drag[1], p[0], p[1]];
    drawMarks();
  });
  const done = (ev) => {
    if (!drag) return;
    drag = null;
    const b = state.box;
    if (Math.abs(b[2] - b[0]) < 4 || Math.abs(b[3] - b[1]) < 4) { state.box = null; drawMarks(); return; }
    state.box = [Math.min(b[0], b[2]), Math.min(b[1], b[3]), Math.max(b[0], b[2]), Math.max(b[1], b[3])];
    $("subject-mode").value = "box";
    syncFields(); drawMarks(); schedule();
  };
  svg.addEventListener("pointerup", done);
  svg.addEventListener("pointercancel", done);
}

function parseNumbers(text, n) {
  const v = text.split(",").map((s) => parseFloat(s));
  return v.length === n && v.every((x) => Number.isFinite(x)) ? v : null;
}

function wireExact() {
  $("box-field").addEventListener("change", () => {
    state.box = parseNumbers($("box-field").value, 4);
    if ($("box-field").value.trim()) $("subject-mode").value = "box";
    drawMarks(); schedule();
  });
  for (const name of ["start", "end"]) {
    $(name).addEventListener("change", () => {
      state[name] = parseNumbers($(name).value, 2);
      drawMarks();
      if ((!$("start").value.trim()) === (!$("end").value.trim())) schedule();
    });
  }
  $("clear-marks").addEventListener("click", () => {
    state.box = state.start = state.end = null;
    if ($("subject-mode").value === "box") $("subject-mode").value = "";
    syncFields(); drawMarks(); schedule();
  });
}

function wireDrop() {
  const drop = $("drop");
  $("photo").addEventListener("change", () => pickPhoto($("photo").files[0]));
  for (const t of ["dragenter", "dragover"]) {
    drop.addEventListener(t, (ev) => { ev.preventDefault(); drop.classList.add("over"); });
  }
  for (const t of ["dragleave", "drop"]) {
    drop.addEventListener(t, () => drop.classList.remove("over"));
  }
  drop.addEventListener("drop", (ev) => {
    ev.preventDefault();
    if (ev.dataTransfer.files.length) pickPhoto(ev.dataTransfer.files[0]);
  });
}

// ---- downloads -----------------------------------------------------------------------
function save(blob, name) {
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = name;
  document.body.appendChild(a);
  a.click();
  setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 60000);
}

function stem(name) { return name.replace(/\.[^.]*$/, "") || "puzzle"; }

async function download(url, name, button, extra) {
  clearErrors();
  button.disabled = true;
  const label = button.textContent;
  button.textContent = "Making the PDF…";
  try {
    const res = await fetch(url, { method: "POST", body: formData(extra) });
    if (!res.ok) { const err = await errorOf(res); showError(err.message, err.field); return; }
    save(await res.blob(), name);
    setStatus(`Downloaded ${name}.`);
  } catch (e) {
    showError("The server cannot be reached. Is dotpuzzle serve still running?");
  } finally {
    button.textContent = label;
    button.disabled = !state.ready;
  }
}

// ---- a page, large -------------------------------------------------------------------
async function openLarge(page) {
  const dlg = $("large"), img = $("large-img");
  const seq = ++state.large;
  $("large-title").textContent = page === 2 ? "Answer key" : "Worksheet";
  img.alt = page === 2 ? "The answer key, large" : "The worksheet, large";
  img.src = $(page === 2 ? "pv-key" : "pv-worksheet").src;   // at once; sharper below
  delete img.dataset.dpi;
  $("large-status").textContent = "Drawing it sharper…";
  if (!dlg.open) dlg.showModal();
  $("large-close").focus();
  try {
    const res = await fetch(`/api/puzzle?format=png&page=${page}&dpi=${LARGE_DPI}`,
      { method: "POST", body: formData(null, state.previewed || fields()) });
    if (seq !== state.large) return;
    if (!res.ok) { $("large-status").textContent = (await errorOf(res)).message; return; }
    const blob = await res.blob();
    if (seq !== state.large) return;
    if (state.largeUrl) URL.revokeObjectURL(state.largeUrl);
    state.largeUrl = URL.createObjectURL(blob);
    img.src = state.largeUrl;
    img.dataset.dpi = String(LARGE_DPI);
    $("large-status").textContent = "";
  } catch (e) {
    if (seq === state.large) $("large-status").textContent = "The server cannot be reached. Is dotpuzzle serve still running?";
  }
}

function wireLarge() {
  const dlg = $("large");
  for (const id of ["open-worksheet", "open-key"]) {
    $(id).addEventListener("click", () => openLarge(Number($(id).dataset.page)));
  }
  $("large-close").addEventListener("click", () => dlg.close());
  dlg.addEventListener("click", (ev) => { if (ev.target === dlg) dlg.close(); });   // the backdrop
  dlg.addEventListener("close", () => { state.large++; });
  $("large-zoom").addEventListener("click", () => {
    const full = $("large-page").classList.toggle("full");
    $("large-zoom").setAttribute("aria-pressed", full ? "true" : "false");
    $("large-zoom").textContent = full ? "Fit to the window" : "Full size";
  });
}

// ---- the book ------------------------------------------------------------------------
function pickBook(files) {
  state.bookFiles = Array.from(files);
  const list = $("book-list");
  list.textContent = "";
  for (const f of state.bookFiles) {
    const li = document.createElement("li");
    li.textContent = f.name;
    list.appendChild(li);
  }
  $("make-book").disabled = state.bookFiles.length === 0;
}

function b64bytes(text) {
  const bin = atob(text);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

async function makeBook() {
  $("err-book").textContent = ""; $("book-status").textContent = "";
  const fd = new FormData();
  for (const [k, v] of Object.entries(fields())) if (k !== "subject" && k !== "start" && k !== "end") fd.append(k, v);
  if ($("book-title").value.trim()) fd.append("book_title", $("book-title").value.trim());
  if ($("cover").checked) fd.append("cover", "true");
  for (const f of state.bookFiles) fd.append("photo", f, f.name);
  const bar = $("book-progress");
  $("book-progress-box").hidden = false;
  bar.max = state.bookFiles.length; bar.value = 0;
  $("make-book").disabled = true;
  try {
    const res = await fetch("/api/book", { method: "POST", body: fd, headers: { Accept: "application/x-ndjson" } });
    if (!res.ok) { const err = await errorOf(res); $("err-book").textContent = err.message; return; }
    await readBook(res, bar);
  } catch (e) {
    $("err-book").textContent = "The server cannot be reached. Is dotpuzzle serve still running?";
  } finally {
    $("make-book").disabled = state.bookFiles.length === 0;
  }
}

async function readBook(res, bar) {
  const reader = res.body.getReader();
  const dec = new TextDecoder();
  let buf = "";
  for (;;) {
    const { value, done } = await reader.read();
    if (value) buf += dec.decode(value, { stream: true });
    let nl;
    while ((nl = buf.indexOf("\n")) >= 0) {
      const ev = JSON.parse(buf.slice(0, nl));
      buf = buf.slice(nl + 1);
      if (ev.error) { $("err-book").textContent = ev.error; return; }
      bar.max = ev.total; bar.value = ev.done;
      $("book-progress-label").textContent = `Making the book: ${ev.done} of ${ev.total} photos`;
      if (ev.pdf) {
        $("book-progress-label").textContent = `The book is made: ${ev.total} of ${ev.total} photos`;
        save(new Blob([b64bytes(ev.pdf)], { type: "application/pdf" }), "book.pdf");
        const left = ev.skipped.map((s) => s.error).join("; ");
        $("book-status").textContent = `Downloaded book.pdf (${ev.total - ev.skipped.length} puzzles).` +
          (left ? ` Left out: ${left}` : "");
      }
    }
    if (done) return;
  }
}

// ---- start ---------------------------------------------------------------------------
async function loadOptions() {
  try {
    const res = await fetch("/api/options");
    state.options = await res.json();
  } catch (e) { return; }
  const sel = $("template");
  sel.textContent = "";
  for (const t of state.options.templates) {
    const o = document.createElement("option");
    o.value = t.name === "classroom" ? "" : t.name;
    o.textContent = t.name;
    o.dataset.description = t.description;
    sel.appendChild(o);
  }
  sel.value = "";                                    // classroom, the command line's default
  describeTemplate();
}

function describeTemplate() {
  const o = $("template").selectedOptions[0];
  $("template-hint").textContent = o ? o.dataset.description || "" : "";
}

function levelChoices() {
  // the detail levels offered follow the number of levels the photo is split into
  const n = Math.min(Math.max(parseInt($("levels").value, 10) || 3, 1), 8);
  const sel = $("level"), was = sel.value;
  sel.textContent = "";
  const add = (value, text) => {
    const o = document.createElement("option");
    o.value = value; o.textContent = text; sel.appendChild(o);
  };
  add("", "As the template says");
  for (let i = 1; i <= n; i++) {
    add(String(i), i === 1 ? "1: the main outlines" : i === n ? `${i}: every detail` : `${i}: more details`);
  }
  sel.value = Number(was) <= n ? was : "";
}

function wireForm() {
  $("options").addEventListener("submit", (ev) => { ev.preventDefault(); schedule(0); });
  $("difficulty").addEventListener("change", () => showDots($("difficulty").value === "dots"));
  $("template").addEventListener("change", describeTemplate);
  $("levels").addEventListener("change", levelChoices);
  for (const el of document.querySelectorAll("#options select, #options input")) {
    el.addEventListener("change", () => schedule());
  }
  $("subject-mode").addEventListener("change", () => { drawMarks(); schedule(); });
  $("download").addEventListener("click", () =>
    download("/api/puzzle", `${stem(state.file.name)}.pdf`, $("download")));
  $("download-set").addEventListener("click", () =>
    download("/api/set", `${stem(state.file.name)}-set.pdf`, $("download-set")));
  $("book-photos").addEventListener("change", () => pickBook($("book-photos").files));
  $("make-book").addEventListener("click", makeBook);
}

document.addEventListener("DOMContentLoaded", () => {
  wireDrop(); wireCanvas(); wireExact(); wireForm(); wireLarge();
  loadOptions();
});
