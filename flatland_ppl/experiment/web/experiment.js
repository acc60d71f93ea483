// The Flatland experiment (Shu et al., CogSci 2020): consent, instructions, three quizzes with a loop back to the
// instructions, practice, test trials (video, then the report), attention checks and a completion code.
// The study's settings are in config.js (window.FLATLAND), written by `flatland experiment build`.
//
// With `flatland experiment serve` every trial is sent to the server as it finishes (POST api/trial) through an
// outbox kept in localStorage: a trial is removed from the outbox only once the server has stored it, so a
// server that is down or killed loses nothing; the outbox is retried every second and before the end. Served
// from a plain static host (no api/), the experiment runs the same and offers jsPsych's own data (JSON) at the
// end, which `flatland experiment export` converts.
"use strict";

(function () {
  const C = window.FLATLAND;
  const params = new URLSearchParams(window.location.search);

  // ------------------------------------------------------------------ seeded randomness (static hosting only)
  function mulberry32(seed) {
    return function () {
      seed = (seed + 0x6d2b79f5) | 0;
      let t = Math.imul(seed ^ (seed >>> 15), 1 | seed);
      t = (t + Math.imul(t ^ (t >>> 7), 61 | t)) ^ t;
      return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
    };
  }
  function hash32(text) {  // FNV-1a
    let h = 0x811c9dc5;
    for (let i = 0; i < text.length; i++) { h ^= text.charCodeAt(i); h = Math.imul(h, 0x01000193); }
    return (h >>> 0) & 0x7fffffff;
  }
  function shuffled(items, random) {
    const a = items.slice();
    for (let i = a.length - 1; i > 0; i--) { const j = Math.floor(random() * (i + 1)); [a[i], a[j]] = [a[j], a[i]]; }
    return a;
  }
  function staticPlan(subject) {
    const seed = params.has("seed") ? parseInt(params.get("seed"), 10) : hash32(`${C.study_id}:${subject}`);
    const listIndex = params.has("list") ? parseInt(params.get("list"), 10) % C.lists.length
                                         : hash32(subject) % C.lists.length;
    const random = mulberry32(seed);
    const order = shuffled(C.lists[listIndex], random);
    const n = Math.min(C.options.attention_checks, Math.max(order.length - 1, 0));
    const after = shuffled(order.slice(1).map((_, i) => i + 1), random).slice(0, n).sort((a, b) => a - b);
    const colours = ["red", "green", "blue", "yellow"];
    return {subject, seed, list_index: listIndex, order, attention_after: after,
            attention_targets: after.map(() => colours[Math.floor(random() * colours.length)]),
            completion_code: "FL" + hash32(`${subject}:${seed}:done`).toString(36).toUpperCase()};
  }

  // ------------------------------------------------------------------------------------- the server's outbox
  const server = {online: false, subject: null, timer: null};
  function outboxKey() { return `flatland:${C.study_id}:${server.subject}:${server.session}:outbox`; }
  function outbox() { return JSON.parse(window.localStorage.getItem(outboxKey()) || "[]"); }
  function saveOutbox(items) { window.localStorage.setItem(outboxKey(), JSON.stringify(items)); }
  async function post(path, body) {
    const response = await fetch(path, {method: "POST", headers: {"Content-Type": "application/json"},
                                        body: JSON.stringify(body), cache: "no-store"});
    if (!response.ok) throw new Error(`${path}: HTTP ${response.status}`);
    return response.json();
  }
  let flushing = null;
  async function sendOutbox() {
    let items = outbox();
    while (items.length) {
      await post("api/trial", items[0]);
      items = outbox().slice(1);
      saveOutbox(items);
    }
  }
  function flush() {  // send the outbox in order; resolves true once it is empty, false if the server did not answer
    if (!server.online) return Promise.resolve(true);
    if (!flushing) {
      flushing = sendOutbox().then(() => true, () => false).then((done) => { flushing = null; return done; });
    }
    return flushing;
  }
  function send(trial) {
    if (!server.online) return;
    saveOutbox(outbox().concat([trial]));
    flush();
  }
  function setSaving(text) {
    const el = document.getElementById("fl-saving");
    if (el) el.textContent = text;
  }

  // ------------------------------------------------------------------------------------------ page snippets
  const P = C.palette;
  function swatch(colour, round) {
    return `<span class="fl-swatch${round ? " fl-round" : ""}" style="background:${colour}"></span>`;
  }
  function agentName(slot) { return `${swatch(P.agents[slot].hex, true)}<b>${P.agents[slot].name} agent</b>`; }
  function corner(name) { return `${swatch(P.landmarks[name], false)}${name} corner`; }
  function goalText(slot, i) {
    const choice = C.goal_choices[slot][i];
    return choice.text.replace(/the (red|green|blue|yellow) corner/, (_, c) => "the " + corner(c))
                      .replace(new RegExp(`the ${P.agents[1 - slot].name} agent`), "the " + agentName(1 - slot));
  }
  const RELATION_TEXT = {
    neutral: "neutral: each minds its own goal",
    friendly: "friendly: one helps the other",
    adversarial: "adversarial: one hinders the other",
  };

  function responseForm(stimulus) {
    const max = C.options.max_goals;
    let html = `<div class="fl-form" data-stimulus="${stimulus}">`;
    for (const slot of [0, 1]) {
      html += `<fieldset class="fl-goals" data-agent="${slot}"><legend>What was the ${agentName(slot)} trying to do?
        Choose ${max === 1 ? "one" : "one or " + (max === 2 ? "two" : max)}.</legend>`;
      C.labels.forEach((label, i) => {
        html += `<label><input type="checkbox" name="goal_${slot}_${i}" value="${i}"> ${goalText(slot, i)}</label>`;
      });
      html += `<p class="fl-error" aria-live="polite"></p></fieldset>`;
    }
    html += `<fieldset><legend>How do the two agents relate to each other?</legend>`;
    for (const r of C.relations) {
      html += `<label><input type="radio" name="relationship" value="${r}" required> ${RELATION_TEXT[r]}</label>`;
    }
    html += `</fieldset><fieldset><legend>Which agent is stronger?</legend>
      <label><input type="radio" name="stronger" value="0" required> the ${agentName(0)}</label>
      <label><input type="radio" name="stronger" value="same" required> they are about as strong</label>
      <label><input type="radio" name="stronger" value="1" required> the ${agentName(1)}</label></fieldset>`;
    if (C.options.ratings) {
      for (const slot of [0, 1]) {
        html += `<fieldset class="fl-ratings"><legend>How likely is each goal for the ${agentName(slot)}?
          (0: surely not, 100: surely)</legend>`;
        C.labels.forEach((label, i) => {
          html += `<label class="fl-rating">${goalText(slot, i)}
            <input type="range" min="0" max="100" value="0" name="rating_${slot}_${i}"></label>`;
        });
        html += `</fieldset>`;
      }
    }
    if (C.options.explanation) {
      html += `<fieldset><legend>In a sentence or two: why did you answer as you did?</legend>
        <textarea name="explanation" rows="3" cols="70" required></textarea></fieldset>`;
    }
    return html + `</div>`;
  }

  function limitGoals(form) {  // 1..max_goals checked per agent, enforced with the browser's own validation
    const max = C.options.max_goals;
    for (const group of form.querySelectorAll(".fl-goals")) {
      const boxes = Array.from(group.querySelectorAll("input[type=checkbox]"));
      const error = group.querySelector(".fl-error");
      const update = () => {
        const n = boxes.filter((b) => b.checked).length;
        boxes.forEach((b) => { b.disabled = !b.checked && n >= max; });
        boxes[0].setCustomValidity(n === 0 ? "Choose at least one goal for this agent." : "");
        error.textContent = n >= max ? `That is the most (${max}): uncheck one to choose another.` : "";
      };
      boxes.forEach((b) => b.addEventListener("change", update));
      update();
    }
  }

  function parseResponse(response) {
    const goals = [[], []];
    const ratings = [Array(C.labels.length).fill(null), Array(C.labels.length).fill(null)];
    for (const [name, value] of Object.entries(response)) {
      let m = name.match(/^goal_(\d)_(\d+)$/);
      if (m) goals[+m[1]].push(C.labels[+m[2]]);
      m = name.match(/^rating_(\d)_(\d+)$/);
      if (m) ratings[+m[1]][+m[2]] = Number(value);
    }
    const stronger = response.stronger;
    return {goals_0: goals[0], goals_1: goals[1], relationship: response.relationship,
            strength_0: stronger === "0" ? 1 : stronger === "1" ? -1 : 0,
            ratings: C.options.ratings ? ratings : null,
            explanation: C.options.explanation ? (response.explanation || "") : null};
  }

  // --------------------------------------------------------------------------------------------- the trials
  function videoTrial(stimulus, kind, position) {
    return {
      type: jsPsychVideoButtonResponse, stimulus: [C.videos[stimulus]], width: C.options.size,
      choices: ["Continue"], response_allowed_while_playing: false, autoplay: true, controls: false,
      prompt: "<p>Watch the video; the button works once it has finished.</p>",
      data: {kind: kind + "_video", stimulus_name: stimulus, position},
    };
  }
  function reportTrial(stimulus, kind, position) {
    return {
      type: jsPsychSurveyHtmlForm, html: responseForm(stimulus), button_label: "Next",
      preamble: kind === "practice" ? "<p class='fl-note'>Practice: these answers are not analysed.</p>" : "",
      on_load: () => limitGoals(document.querySelector("#jspsych-survey-html-form")),
      data: {kind, stimulus_name: stimulus, position},
      on_finish: (data) => Object.assign(data, parseResponse(data.response)),
    };
  }
  function attentionTrial(target, number) {
    const options = ["red", "green", "blue", "yellow"];
    return {
      type: jsPsychSurveyMultiChoice,
      questions: [{prompt: `This question checks that you are reading. Please choose <b>${target}</b> below.`,
                   options, required: true, name: "attention", horizontal: true}],
      data: {kind: "attention", check: number, target},
      on_finish: (data) => { data.passed = data.response.attention === target; },
    };
  }

  const QUIZZES = [
    {quiz: "goals", prompt: "Which of these can be an agent's goal?",
     options: ["to change the colour of a corner", "to get the ball to a coloured corner",
               "to make the walls move"], correct: 1},
    {quiz: "relationship", prompt: "An agent that tries to stop the other agent from reaching its goal is ...",
     options: ["friendly: it helps the other", "adversarial: it hinders the other", "neutral"], correct: 1},
    {quiz: "strength", prompt: "A stronger agent ...",
     options: ["is always bigger", "pushes things harder, so it moves the ball or the other agent more easily",
               "is always faster at the start"], correct: 1},
  ];

  function instructionPages(example) {
    const intro = `<h2>Flatland</h2><p>You will watch short silent videos of a small world seen from above, and
      answer questions about what its inhabitants want.</p>`;
    const world = `<h2>The world</h2>
      <video class="fl-example" src="${C.videos[example]}" autoplay loop muted playsinline width="${C.options.size}">
      </video>
      <p>The two coloured circles, the ${agentName(0)} and the ${agentName(1)}, are <b>agents</b>: they move
      by pushing themselves, and they can grab, pull and push things. The ${swatch(P.object, true)}<b>grey
      circle</b> is a <b>ball</b>; it moves only when something pushes it. The coloured squares in the corners are
      landmarks: the ${corner("red")}, ${corner("green")}, ${corner("blue")} and ${corner("yellow")}. Dark lines
      are walls.</p>`;
    const goals = `<h2>Goals</h2><p>Each agent has a goal of its own: to get <b>itself</b> to one of the corners,
      to get <b>the ball</b> to one of the corners, or to <b>approach</b> the other agent or the ball. Some agents
      also care about the other agent: they <b>help</b> it reach its goal, or <b>hinder</b> it.</p>
      <p>After each video you choose one or two goals for each agent.</p>`;
    const relation = `<h2>Relationship and strength</h2><p>The agents' relationship is <b>friendly</b> when one
      helps the other, <b>adversarial</b> when one hinders the other, and <b>neutral</b> when each minds its own
      goal.</p><p>Agents differ in <b>strength</b>: a stronger agent pushes harder, so it moves the ball (and the
      other agent) more easily. After each video you say which agent seemed stronger.</p>
      <p>Next come three questions to check that everything is clear.</p>`;
    return [intro, world, goals, relation];
  }

  function buildTimeline(plan) {
    const timeline = [];
    const allVideos = Object.values(C.videos);
    timeline.push({type: jsPsychPreload, video: allVideos, data: {kind: "preload"}});
    timeline.push({
      type: jsPsychHtmlButtonResponse, stimulus: C.consent_html, choices: ["I agree", "I do not agree"],
      data: {kind: "consent", consent_sha256: C.consent_sha256},
      on_finish: (data) => {
        data.consented = data.response === 0;
        if (!data.consented) {
          jsPsych.abortExperiment("<p>You chose not to take part. Thank you; you may close this page.</p>");
        }
      },
    });
    let attempt = 0;
    const instructions = {type: jsPsychInstructions, pages: instructionPages(C.practice[0] || plan.order[0]),
                          show_clickable_nav: true, allow_backward: true, data: {kind: "instructions"},
                          on_start: (trial) => { attempt += 1; trial.data.attempt = attempt; }};
    const quizzes = QUIZZES.map((q) => ({
      type: jsPsychSurveyMultiChoice,
      questions: [{prompt: q.prompt, options: q.options, required: true, name: q.quiz}],
      data: {kind: "quiz", quiz: q.quiz},
      on_finish: (data) => {
        data.attempt = attempt;
        data.answer = data.response[q.quiz];
        data.passed = data.answer === q.options[q.correct];
      },
    }));
    const feedback = {
      timeline: [{type: jsPsychHtmlButtonResponse, choices: ["Read the instructions again"],
                  stimulus: "<p>Not every answer was right. Please read the instructions again.</p>",
                  data: {kind: "quiz_feedback"}}],
      conditional_function: () => !quizPassed(),
    };
    function quizPassed() {
      const last = jsPsych.data.get().filter({kind: "quiz", attempt}).values();
      return last.length === QUIZZES.length && last.every((d) => d.passed);
    }
    timeline.push({timeline: [instructions, ...quizzes, feedback], loop_function: () => !quizPassed()});
    C.practice.forEach((stimulus, i) => {
      if (i === 0) {
        timeline.push({type: jsPsychHtmlButtonResponse, choices: ["Start the practice"], data: {kind: "message"},
                       stimulus: `<p>All right! First, ${C.practice.length} practice videos.</p>`});
      }
      timeline.push(videoTrial(stimulus, "practice", i), reportTrial(stimulus, "practice", i));
    });
    timeline.push({type: jsPsychHtmlButtonResponse, choices: ["Start"], data: {kind: "message"},
                   stimulus: `<p>Now the ${plan.order.length} videos of the study.</p>`});
    plan.order.forEach((stimulus, i) => {
      timeline.push(videoTrial(stimulus, "test", i), reportTrial(stimulus, "response", i));
      const k = plan.attention_after.indexOf(i);
      if (k >= 0) timeline.push(attentionTrial(plan.attention_targets[k], k));
    });
    timeline.push({
      type: jsPsychHtmlButtonResponse, choices: [], data: {kind: "saving"},
      stimulus: "<p id='fl-saving'>Saving your answers ...</p>",
      on_load: async () => {
        let code = plan.completion_code;
        if (server.online) {
          while (!(await flush())) {
            setSaving("Saving your answers ... (the server does not answer yet; please keep this page open)");
            await new Promise((r) => setTimeout(r, 1000));
          }
          while (true) {
            try { code = (await post("api/finish", {subject: plan.subject})).completion_code; break; }
            catch (err) { await new Promise((r) => setTimeout(r, 1000)); }
          }
        }
        jsPsych.finishTrial({completion_code: code});
      },
    });
    timeline.push({
      type: jsPsychHtmlButtonResponse, choices: server.online ? [] : ["Download my data"],
      data: {kind: "end"},
      stimulus: () => {
        const code = jsPsych.data.get().filter({kind: "saving"}).values()[0].completion_code;
        return `<h2>Thank you!</h2><p>Your completion code is <b id="fl-code">${code}</b>.</p>`;
      },
      on_finish: () => { jsPsych.data.get().localSave("json", `flatland_${plan.subject}.json`); },
    });
    return timeline;
  }

  // ----------------------------------------------------------------------------------------------- starting
  const jsPsych = initJsPsych({
    on_trial_finish: (data) => {
      if (["preload", "saving", "end"].includes(data.kind)) return;
      send({subject: server.subject, session: server.session, trial_index: data.trial_index, kind: data.kind || "other",
            stimulus: data.stimulus_name || null, data});
    },
  });
  window.flatlandJsPsych = jsPsych;  // for tests and for the console

  async function start() {
    const external = params.get("subject") || params.get("PROLIFIC_PID") || params.get("workerId") || null;
    let plan = null;
    try {
      const response = await fetch("api/start", {
        method: "POST", headers: {"Content-Type": "application/json"}, cache: "no-store",
        body: JSON.stringify({subject: external, study_id: C.study_id, user_agent: navigator.userAgent}),
      });
      if (response.ok) {
        plan = await response.json();
        server.online = true;
      } else if (response.status === 409 || response.status === 400) {
        const reason = await response.json();
        document.body.innerHTML = `<p class="fl-stop">${reason.error}</p>`;
        return;
      }
    } catch (err) { /* a static host: no server */ }
    if (!plan) plan = staticPlan(external || `anon-${Date.now().toString(36)}`);
    server.subject = plan.subject;
    server.session = plan.session || 1;
    jsPsych.data.addProperties({subject: plan.subject, study_id: C.study_id, list_index: plan.list_index,
                                session: server.session, subject_seed: plan.seed, order: plan.order.join(";"),
                                hosting: server.online ? "flatland-server" : "static"});
    server.timer = setInterval(flush, 1000);
    flush();
    jsPsych.run(buildTimeline(plan));
  }
  window.addEventListener("load", start);
})();
