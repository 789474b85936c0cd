// The review page: kept answers, newest first; the operator marks the truth of each with one
// key (y / n / s, arrows to move) or one click, written at once (POST /v1/kept/ID/label).
// The access token, when the service wants one, is asked once and kept in sessionStorage.
"use strict";
(() => {
  const TOKEN_KEY = "inon-token";
  const PAGE = 100;
  const review = { items: [], questions: [], cursor: -1, timings: [], pending: 0, before: null,
    more: false };
  window.inonReview = review; // for scripts that measure the page (key -> label written)
  const $ = (id) => document.getElementById(id);

  function showError(message) {
    $("error").textContent = message;
    $("error").hidden = !message;
  }

  function askToken() {
    $("token-form").hidden = false;
    $("token-input").focus();
  }

  async function api(path, options = {}) {
    const headers = Object.assign({}, options.headers || {});
    const token = sessionStorage.getItem(TOKEN_KEY);
    if (token) headers["Authorization"] = "Bearer " + token;
    const response = await fetch(path, Object.assign({}, options, { headers }));
    if (response.status === 401) {
      askToken();
      throw new Error("this service needs its access token");
    }
    const body = await response.json();
    if (!response.ok) throw new Error(body.error || `HTTP ${response.status}`);
    return body;
  }

  function said(answer, relation) {
    const p = answer[`p_${relation}`];
    const decided = answer.decision ? answer.decision[relation] : null;
    const verdict = decided || (p >= 0.5 ? "yes" : "no");
    return `said ${verdict} (P ${p.toFixed(2)})`;
  }

  function relationsOf(item) {
    const answer = item.answer;
    const out = [];
    if (answer.p_in !== null && answer.p_in !== undefined && answer.target_is_container) out.push("in");
    if (answer.p_on !== null && answer.p_on !== undefined) out.push("on");
    return out;
  }

  // What the detector looked at: the answer's own record of it when the model gives one, else
  // the target location the request named; boxes are (u0, v0, u1, v1) in the scan's pixels.
  function lookedAtBox(item) {
    const own = item.answer.looked_at;
    if (own && own.box) return { box: own.box, size: own.image_size || [item.width, item.height] };
    const given = item.looked_at && item.looked_at.target_location;
    if (given && given.box) {
      return { box: given.box, size: given.image_size || [item.width, item.height] };
    }
    return null;
  }

  function thumb(src, caption, looked) {
    const box = document.createElement("div");
    box.className = "thumb";
    const img = document.createElement("img");
    img.alt = caption;
    if (src) img.src = src;
    box.append(img);
    if (looked) {
      const [u0, v0, u1, v1] = looked.box;
      const [w, h] = looked.size;
      const frame = document.createElement("div");
      frame.className = "box";
      frame.style.left = `${(100 * u0) / w}%`;
      frame.style.top = `${(100 * v0) / h}%`;
      frame.style.width = `${(100 * (u1 - u0)) / w}%`;
      frame.style.height = `${(100 * (v1 - v0)) / h}%`;
      box.append(frame);
    }
    const cap = document.createElement("span");
    cap.className = "cap";
    cap.textContent = caption;
    box.append(cap);
    return box;
  }

  function truthOf(item, relation) {
    const value = item[`label_${relation}`];
    return value === null || value === undefined ? "" : value ? "yes" : "no";
  }

  function render(item) {
    const row = document.createElement("div");
    row.className = "item" + (item.skipped ? " skipped" : "");
    row.id = `kept-${item.id}`;
    row.dataset.id = item.id;
    const thumbs = document.createElement("div");
    thumbs.className = "thumbs";
    const looked = lookedAtBox(item);
    const pictures = item.thumbnails || {};
    thumbs.append(thumb(pictures.pre, "pre", looked), thumb(pictures.post, "post", looked));
    const about = document.createElement("div");
    about.className = "about";
    const objects = document.createElement("div");
    objects.className = "objects";
    objects.textContent = `${item.grasped} → ${item.target}`;
    const when = document.createElement("div");
    when.className = "muted";
    when.textContent = `${new Date(item.created * 1000).toLocaleString()} · ${item.source} · ` +
      `model ${item.model}`;
    about.append(objects, when);
    const questions = document.createElement("div");
    questions.className = "questions";
    for (const relation of relationsOf(item)) {
      const q = document.createElement("div");
      q.className = "question";
      q.dataset.relation = relation;
      q.dataset.truth = truthOf(item, relation);
      q.id = `q-${item.id}-${relation}`;
      const name = document.createElement("span");
      name.className = "rel";
      name.textContent = relation.toUpperCase();
      const verdict = document.createElement("span");
      verdict.className = "said";
      verdict.textContent = said(item.answer, relation);
      const yes = document.createElement("button");
      yes.type = "button";
      yes.className = "yes";
      yes.textContent = "yes";
      const no = document.createElement("button");
      no.type = "button";
      no.className = "no";
      no.textContent = "no";
      q.append(name, verdict, yes, no);
      questions.append(q);
      const entry = { item, relation, element: q, row };
      review.questions.push(entry);
      yes.addEventListener("click", () => { moveTo(review.questions.indexOf(entry)); mark(entry, true); });
      no.addEventListener("click", () => { moveTo(review.questions.indexOf(entry)); mark(entry, false); });
    }
    if (!relationsOf(item).length) {
      review.questions.push({ item, relation: null, element: row, row });
    }
    const skip = document.createElement("button");
    skip.type = "button";
    skip.className = "skip";
    skip.textContent = "skip";
    skip.addEventListener("click", () => skipItem(item, row));
    questions.append(skip);
    row.append(thumbs, about, questions);
    return row;
  }

  function moveTo(index) {
    if (index < 0 || index >= review.questions.length) return;
    const old = review.questions[review.cursor];
    if (old) {
      old.element.classList.remove("current");
      old.row.classList.remove("current");
    }
    review.cursor = index;
    const now = review.questions[index];
    now.element.classList.add("current");
    now.row.classList.add("current");
    now.row.scrollIntoView({ block: "nearest" });
    if (index >= review.questions.length - 3 && review.more) loadMore();
  }

  function send(item, body, element) {
    const started = performance.now();
    element.dataset.saved = "pending";
    review.pending += 1;
    return api(`/v1/kept/${item.id}/label`, {
      method: "POST",
      headers: { "content-type": "application/json" },
      body: JSON.stringify(body),
    })
      .then((record) => {
        Object.assign(item, record);
        element.dataset.saved = "saved";
        review.timings.push(performance.now() - started);
        updateCounts(1);
      })
      .catch((error) => {
        element.dataset.saved = "failed";
        showError(error.message);
      })
      .finally(() => { review.pending -= 1; });
  }

  function mark(entry, value) {
    if (!entry.relation) return;
    entry.element.dataset.truth = value ? "yes" : "no";
    send(entry.item, { [entry.relation]: value }, entry.element);
    moveTo(review.cursor + 1);
  }

  function skipItem(item, row) {
    row.classList.add("skipped");
    send(item, { skip: true }, row);
    const next = review.questions.findIndex((q, i) => i > review.cursor && q.item !== item);
    if (next >= 0) moveTo(next);
  }

  let counts = null;
  function updateCounts(marked) {
    if (!counts) return;
    $("counts").textContent = `${counts.answers} kept answers, ${counts.labelled} labelled` +
      (marked ? `; ${review.timings.length} marks written here` : "");
  }

  async function loadMore() {
    if (review.loading) return;
    review.loading = true;
    try {
      const query = `limit=${PAGE}` + (review.before ? `&before=${review.before}` : "");
      const page = await api(`/v1/kept?${query}`);
      counts = page.counts;
      for (const item of page.answers) $("list").append(render(item));
      if (page.answers.length) review.before = page.answers[page.answers.length - 1].seq;
      review.items.push(...page.answers);
      review.more = page.more;
      $("more").hidden = !page.more;
      $("token-form").hidden = true;
      showError("");
      updateCounts(0);
      if (review.cursor < 0 && review.questions.length) {
        const open = review.questions.findIndex((q) => q.relation && !q.element.dataset.truth);
        moveTo(open >= 0 ? open : 0);
      }
      if (!review.items.length) $("list").textContent = "No kept answers yet.";
      $("list").dataset.state = "ready";
    } catch (error) {
      showError(error.message);
      $("list").dataset.state = "error";
    } finally {
      review.loading = false;
    }
  }

  document.addEventListener("keydown", (event) => {
    if (event.target && event.target.tagName === "INPUT") return;
    if (event.ctrlKey || event.metaKey || event.altKey) return;
    const entry = review.questions[review.cursor];
    const key = event.key.toLowerCase();
    if (key === "arrowdown" || key === "arrowright") moveTo(review.cursor + 1);
    else if (key === "arrowup" || key === "arrowleft") moveTo(review.cursor - 1);
    else if (!entry) return;
    else if (key === "y") mark(entry, true);
    else if (key === "n") mark(entry, false);
    else if (key === "s") skipItem(entry.item, entry.row);
    else return;
    event.preventDefault();
  });

  $("token-form").addEventListener("submit", (event) => {
    event.preventDefault();
    sessionStorage.setItem(TOKEN_KEY, $("token-input").value.trim());
    $("token-input").value = "";
    loadMore();
  });
  $("more").addEventListener("click", loadMore);
  loadMore();
})();
