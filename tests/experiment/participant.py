"""A simulated participant for the browser test: drives the experiment page with Playwright, screen by screen,
the way a person would (clicking labels, buttons and the video's Continue), with scripted answers."""

from __future__ import annotations

from dataclasses import dataclass, field

QUIZ_RIGHT = {"goals": "to get the ball to a coloured corner",
              "relationship": "adversarial: it hinders the other",
              "strength": "pushes things harder, so it moves the ball or the other agent more easily"}
QUIZ_WRONG = {"goals": "to change the colour of a corner"}


@dataclass
class Answers:
    """What the participant answers: goal label indices per agent, relationship, stronger ('0', 'same', '1')."""

    goals: tuple[tuple[int, ...], tuple[int, ...]] = ((8,), (0, 10))
    relationship: str = "friendly"
    stronger: str = "0"
    ratings: tuple[int, ...] = ()  # 0-100 per goal label (both agents), when the study asks for ratings
    explanation: str = "The pink one pushed the ball away."
    fail_quiz_rounds: int = 0  # rounds of the quizzes answered wrongly before answering right
    fail_attention: bool = False
    done: list = field(default_factory=list)  # (kind, stimulus) of each report given, in order


def screen(page) -> str:
    """Which screen is showing: the ``kind`` of the current trial (consent, instructions, quiz, attention, ...,
    ``end`` once the completion code shows)."""
    return page.evaluate("""() => {
        if (document.querySelector('#fl-code')) return 'end';
        const jsPsych = window.flatlandJsPsych;
        const trial = jsPsych && jsPsych.getCurrentTrial();
        return trial && trial.data && trial.data.kind ? trial.data.kind : 'other';
    }""")


def take_part(page, url: str, answers: Answers, *, until=None, timeout_s: float = 120) -> str | None:
    """Go through the experiment at ``url``; returns the completion code. ``until(page, answers)`` may stop early
    (returns None then) — it is asked after every report."""
    import time

    page.goto(url)
    rounds = 0
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        now = screen(page)
        if now == "end":
            return page.inner_text("#fl-code")
        if now in ("saving", "other", "preload"):
            page.wait_for_timeout(100)
        elif now in ("consent", "message", "quiz_feedback"):
            page.wait_for_selector(".jspsych-btn")
            if now == "quiz_feedback":
                rounds += 1
            page.click(".jspsych-btn >> nth=0")
        elif now == "instructions":
            while page.is_visible("#jspsych-instructions-next"):
                page.click("#jspsych-instructions-next")
        elif now == "quiz":
            quiz = page.evaluate("() => window.flatlandJsPsych.getCurrentTrial().data.quiz")
            wrong = rounds < answers.fail_quiz_rounds and quiz in QUIZ_WRONG
            page.check(f"input[type=radio][value='{(QUIZ_WRONG if wrong else QUIZ_RIGHT)[quiz]}']")
            page.click("#jspsych-survey-multi-choice-next")
        elif now == "attention":
            target = page.evaluate("() => window.flatlandJsPsych.getCurrentTrial().data.target")
            options = ["red", "green", "blue", "yellow"]
            choice = options[(options.index(target) + 1) % 4] if answers.fail_attention else target
            page.check(f"input[type=radio][value='{choice}']")
            page.click("#jspsych-survey-multi-choice-next")
        elif now in ("practice_video", "test_video"):
            page.wait_for_selector(".jspsych-btn:not([disabled])", timeout=30000)
            page.click(".jspsych-btn")
        elif now in ("practice", "response"):
            page.wait_for_selector(".fl-form")
            data = page.evaluate("() => window.flatlandJsPsych.getCurrentTrial().data")
            for agent, chosen in enumerate(answers.goals):
                for g in chosen:
                    page.check(f"input[name=goal_{agent}_{g}]")
            page.check(f"input[name=relationship][value={answers.relationship}]")
            page.check(f"input[name=stronger][value='{answers.stronger}']")
            for agent in (0, 1):
                for g, value in enumerate(answers.ratings):
                    if page.locator(f"input[name=rating_{agent}_{g}]").count():
                        page.fill(f"input[name=rating_{agent}_{g}]", str(value))
            if page.locator("textarea[name=explanation]").count():
                page.fill("textarea[name=explanation]", answers.explanation)
            page.click("#jspsych-survey-html-form-next")
            answers.done.append((data["kind"], data["stimulus_name"]))
            if until is not None and until(page, answers):
                return None
        else:
            raise AssertionError(f"unexpected screen {now!r}")
        page.wait_for_timeout(30)
    raise TimeoutError(f"the experiment did not end within {timeout_s} s (last screen: {screen(page)})")
