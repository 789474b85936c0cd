// The page of `inon serve`: gathers two scans (files, a bag, or a simulated sample), posts
// them to /v1/predict as a robot would, and shows the verdict with the change images.
// A link like /?sample=GRASPED,TARGET&trial=0&predict=1 picks a sample and asks at once.
"use strict";

const state = { files: {} };
const $ = (id) => document.getElementById(id);

function setStatus(text, stateName) {
  const status = $("status");
  status.textContent = text;
  status.dataset.state = stateName;
}

function showError(message) {
  const box = $("error");
  box.textContent = message;
  box.hidden = !message;
  if (message) setStatus("", "error");
}

async function getJSON(url, options) {
  const response = await fetch(url, options);
  let body;
  try {
    body = await response.json();
  } catch (e) {
    throw new Error(`HTTP ${response.status} from ${url}`);
  }
  if (!response.ok) throw new Error(body.error || `HTTP ${response.status}`);
  return body;
}

function setFile(field, blob, name) {
  state.files[field] = { blob, name };
  const label = document.querySelector(`.drop[data-field="${field}"]`);
  label.classList.add("filled");
  label.firstChild.textContent = `${field.replace("_", " ")}: ${name} `;
  if (field === "bag") {
    for (const other of ["pre_color", "pre_depth", "post_color", "post_depth"]) clearFile(other);
  } else {
    clearFile("bag");
  }
}

function clearFile(field) {
  delete state.files[field];
  const label = document.querySelector(`.drop[data-field="${field}"]`);
  label.classList.remove("filled");
  label.firstChild.textContent = field === "bag" ? ".bag / .mcap" : field.split("_")[1] === "color" ? "colour" : "depth";
}

function wireDrops() {
  for (const label of document.querySelectorAll(".drop")) {
    const field = label.dataset.field;
    const input = label.querySelector("input");
    input.addEventListener("change", () => {
      if (input.files.length) setFile(field, input.files[0], input.files[0].name);
    });
    label.addEventListener("dragover", (event) => { event.preventDefault(); label.classList.add("over"); });
    label.addEventListener("dragleave", () => label.classList.remove("over"));
    label.addEventListener("drop", (event) => {
      event.preventDefault();
      label.classList.remove("over");
      const file = event.dataTransfer.files[0];
      if (file) setFile(field, file, file.name);
    });
  }
}

function dataUriBlob(uri) {
  const [head, data] = uri.split(",");
  const bytes = Uint8Array.from(atob(data), (c) => c.charCodeAt(0));
  return new Blob([bytes], { type: head.slice(5).split(";")[0] });
}

async function loadSample(grasped, target, trial) {
  setStatus(`simulating ${grasped} → ${target}, trial ${trial}…`, "busy");
  const query = new URLSearchParams({ grasped, target, trial: String(trial) });
  const sample = await getJSON(`/v1/samples/trial?${query}`);
  for (const [field, uri] of Object.entries(sample.files)) {
    setFile(field, dataUriBlob(uri), `${field}.png (simulated)`);
  }
  state.imageSize = [sample.width, sample.height];
  $("grasped").value = sample.grasped;
  $("target").value = sample.target;
  const outcome = (v) => (v === null ? "n/a" : v ? "yes" : "no");
  $("sample-note").textContent = `simulated ${sample.width}x${sample.height}; the simulator says ` +
    `IN ${outcome(sample.simulated_in)}, ON ${outcome(sample.simulated_on)}`;
  setStatus("sample ready", "ready");
  return sample;
}

function showAnswer(answer) {
  $("answer").hidden = false;
  for (const relation of ["in", "on"]) {
    const p = answer[`p_${relation}`];
    const box = $(`relation-${relation}`);
    box.classList.remove("yes", "no", "abstain");
    let decision = "–";
    if (p !== null && p !== undefined) {
      decision = answer.decision ? answer.decision[relation] : p >= 0.5 ? "yes" : "no";
      box.classList.add(decision);
      $(`p-${relation}`).textContent = `P(${relation}) = ${p.toFixed(3)}` +
        (answer.calibrated ? " (calibrated)" : "");
    } else {
      $(`p-${relation}`).textContent = "not in this model";
    }
    $(`decision-${relation}`).textContent = decision;
  }
  const notes = [];
  if (!answer.target_is_container) notes.push("the target is not a container: IN models were trained on containers only");
  if (answer.scan_used === false) notes.push("answered from object data alone (no scans)");
  $("answer-note").textContent = notes.join("; ");
  const images = answer.images;
  for (const [key, id] of [["pre", "img-pre"], ["post", "img-post"], ["color_change", "img-color-change"], ["depth_change", "img-depth-change"]]) {
    const img = $(id);
    img.closest("figure").hidden = !images;
    if (images) img.src = images[key];
  }
  drawLooked(answer.looked_at, Boolean(images));
  if (images) $("depth-caption").textContent = `depth change, ±${(images.depth_range_m * 100).toFixed(1)} cm (blue: nearer after)`;
  const shown = { ...answer };
  delete shown.images;
  $("answer-json").textContent = JSON.stringify(shown, null, 2);
}

// The box the detector read (solid) and, when it found several, each candidate (dashed), over
// the pre and post images; the boxes are in the colour image's pixels (looked_at.image_size).
function drawLooked(looked, shown) {
  for (const old of document.querySelectorAll(".looked")) old.remove();
  const note = $("looked-note");
  note.textContent = "";
  if (!looked || !shown) return;
  const [width, height] = looked.image_size;
  const boxes = [[looked.box, "looked", "box"]];
  if (looked.source === "several candidates") {
    looked.candidates.forEach((box, i) => boxes.push([box, "looked candidate", `candidate-${i}`]));
  }
  for (const which of ["pre", "post"]) {
    for (const [box, classes, name] of boxes) {
      const div = document.createElement("div");
      div.className = classes;
      div.id = `${name}-${which}`;
      div.style.left = `${(100 * box[0]) / width}%`;
      div.style.top = `${(100 * box[1]) / height}%`;
      div.style.width = `${(100 * (box[2] - box[0])) / width}%`;
      div.style.height = `${(100 * (box[3] - box[1])) / height}%`;
      $(`frame-${which}`).appendChild(div);
    }
  }
  const [u0, v0, u1, v1] = looked.box;
  const words = {
    given: "at the target location given",
    found: "at the target it found in the pre scan",
    "several candidates": "nowhere: it found several candidate targets (dashed); click the one on the pre image and ask again",
    "not found": "at the middle: nothing stands out of the table in the pre scan",
    "whole image": "at the whole image (this model reads all of it)",
  };
  note.textContent = `looked at ${u0},${v0} to ${u1},${v1} (${width}x${height} pixels), ` +
    (words[looked.source] || looked.source);
}

function pickTarget(event) {
  const img = event.currentTarget;
  const [width, height] = state.imageSize || [img.naturalWidth, img.naturalHeight];
  const u = Math.round((event.offsetX / img.clientWidth) * width - 0.5);
  const v = Math.round((event.offsetY / img.clientHeight) * height - 0.5);
  $("target-pixel").value = `${Math.max(0, u)},${Math.max(0, v)}`;
}

function objectsChosen() {
  const grasped = $("grasped").value.trim();
  const target = $("target").value.trim();
  if (!grasped || !target) throw new Error("choose the grasped and the target object");
  return { grasped, target };
}

async function predict() {
  showError("");
  const { grasped, target } = objectsChosen();
  const form = new FormData();
  form.append("grasped", grasped);
  form.append("target", target);
  form.append("min_confidence", $("min-confidence").value);
  form.append("images", "true");
  const pixel = $("target-pixel").value.trim();
  if (pixel) form.append("target_pixel", pixel);
  const fields = Object.keys(state.files);
  if (!fields.length) throw new Error("drop two scans or a bag first, or simulate a sample");
  for (const field of fields) form.append(field, state.files[field].blob, state.files[field].name);
  setStatus("asking…", "busy");
  const started = performance.now();
  const answer = await getJSON("/v1/predict", { method: "POST", body: form });
  if (answer.looked_at) state.imageSize = answer.looked_at.image_size;
  showAnswer(answer);
  setStatus(`answered in ${Math.round(performance.now() - started)} ms`, "done");
}

async function predictObjects() {
  showError("");
  const { grasped, target } = objectsChosen();
  setStatus("asking…", "busy");
  const answer = await getJSON("/v1/predict/objects", {
    method: "POST",
    headers: { "Content-Type": "application/json" },
    body: JSON.stringify({ grasped, target, min_confidence: Number($("min-confidence").value) }),
  });
  showAnswer(answer);
  setStatus("answered from object data alone", "done");
}

function guarded(action) {
  return async () => {
    for (const button of document.querySelectorAll("button")) button.disabled = true;
    try {
      await action();
    } catch (error) {
      showError(error.message);
    } finally {
      for (const button of document.querySelectorAll("button")) button.disabled = false;
    }
  };
}

async function start() {
  wireDrops();
  $("min-confidence").addEventListener("input", () => {
    $("confidence-value").textContent = Number($("min-confidence").value).toFixed(2);
  });
  $("predict-button").addEventListener("click", guarded(predict));
  $("img-pre").addEventListener("click", pickTarget);
  $("objects-button").addEventListener("click", guarded(predictObjects));
  $("sample-button").addEventListener("click", guarded(async () => {
    const [grasped, target] = $("sample-pair").value.split("|");
    await loadSample(grasped, target, Number($("sample-trial").value) || 0);
  }));
  const [card, objects, samples] = await Promise.all([
    getJSON("/v1/model"), getJSON("/v1/objects"), getJSON("/v1/samples"),
  ]);
  const accuracy = Object.entries(card.relations)
    .map(([r, info]) => `${r.toUpperCase()} test ${info.test_accuracy === null ? "n/a" : info.test_accuracy.toFixed(2)}`)
    .join(", ");
  $("model-line").textContent = `model ${card.row || "(unnamed)"} · ${accuracy} · ` +
    `${card.calibrated ? "calibrated on dev" : "not calibrated"} · ${card.objects} objects`;
  for (const o of objects.objects) {
    const option = document.createElement("option");
    option.value = o.name;
    option.label = o.container ? "container" : "";
    $("object-names").appendChild(option);
  }
  for (const pair of samples.pairs) {
    const option = document.createElement("option");
    option.value = `${pair.grasped}|${pair.target}`;
    option.textContent = `${pair.grasped} → ${pair.target} (${pair.fold})`;
    $("sample-pair").appendChild(option);
  }
  $("sample-box").hidden = !samples.pairs.length;
  const params = new URLSearchParams(location.search);
  if (params.get("sample")) {
    const [grasped, target] = params.get("sample").split(",");
    const option = [...$("sample-pair").options].find((o) => o.value === `${grasped}|${target}`);
    if (option) $("sample-pair").value = option.value;
    $("sample-trial").value = params.get("trial") || "0";
    if (params.get("min_confidence")) $("min-confidence").value = params.get("min_confidence");
    if (params.get("target_pixel")) $("target-pixel").value = params.get("target_pixel");
    $("confidence-value").textContent = Number($("min-confidence").value).toFixed(2);
    await guarded(async () => {
      await loadSample(grasped, target, Number(params.get("trial") || 0));
      if (params.get("predict")) await predict();
    })();
  } else {
    setStatus("ready", "ready");
  }
}

start().catch((error) => showError(error.message));
