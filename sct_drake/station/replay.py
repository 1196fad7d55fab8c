"""Replays that explain themselves: captions over the Meshcat StaticHtml, following its animation.

:func:`with_overlay` puts the captions into the self-contained page: a box over the scene that
follows the animation's time, and the whole timeline as a list below it. :class:`Narration`
collects the captions of a run (:meth:`Narration.observe`); :func:`iframe` embeds a page in a
notebook output. Details: docs/design-notes.md.
"""

from __future__ import annotations

import html as html_lib
import json
from dataclasses import dataclass, field

from sct_drake.station.explanation import Caption, describe_status

OVERLAY_ID = "sct-drake-explanation"
#: Caption kinds whose detail the timeline list repeats.
OUTCOMES = ("refused", "completed", "aborted")
#: Border colour of the caption box per caption kind (no red: red is what the scene highlights).
KIND_COLORS = {
    "default": "#9aa4b2",
    "checking": "#f2c14e",
    "active": "#4ea3ff",
    "refused": "#ff9f1c",
    "completed": "#3ecf6e",
    "aborted": "#c9a0ff",
    "guiding": "#2ed3e6",
    "walls": "#ff4d6d",
}


@dataclass(frozen=True)
class Entry:
    time_s: float
    caption: Caption


@dataclass
class Narration:
    """Captions over time; ``title`` heads the box, ``legend`` explains what is drawn."""

    title: str = ""
    legend: list[str] = field(default_factory=list)
    entries: list[Entry] = field(default_factory=list)
    _last_time: float = 0.0
    _task: str | None = None

    def say(self, time_s: float, caption: Caption) -> None:
        """Adds ``caption`` from ``time_s`` on (nothing if it is the current one)."""
        if not self.entries or self.entries[-1].caption != caption:
            time_s = max(float(time_s), self.entries[-1].time_s if self.entries else 0.0)
            self.entries.append(Entry(time_s, caption))

    def observe(self, time_s: float, status: dict, handles=None, *, plan: dict | None = None, control_mode: str | None = None) -> Caption:
        """The caption of the state machine's ``status`` at check time ``time_s``. A change is dated
        at the previous check (it happened in between, and the replay shows it from there)."""
        if status.get("task"):
            self._task = status["task"]
        caption = describe_status(status, handles, task=self._task, plan=plan, control_mode=control_mode)
        self.say(self._last_time, caption)
        self._last_time = float(time_s)
        return caption

    def caption_at(self, time_s: float) -> Caption | None:
        current = None
        for entry in self.entries:
            if entry.time_s <= time_s + 1e-9:
                current = entry.caption
        return current

    def to_json(self) -> list[dict]:
        return [
            {"t": entry.time_s, "headline": entry.caption.headline, "detail": entry.caption.detail, "kind": entry.caption.kind}
            for entry in self.entries
        ]


_STYLE = f"""
#{OVERLAY_ID} {{ position: fixed; left: 12px; top: 12px; max-width: 480px; z-index: 10; padding: 10px 14px;
  background: rgba(22, 24, 30, 0.84); color: #f4f4f4; border-left: 6px solid #9aa4b2; border-radius: 6px;
  font: 14px/1.35 system-ui, -apple-system, "Segoe UI", sans-serif; pointer-events: none; }}
#{OVERLAY_ID} .title {{ font-size: 12px; color: #b8c0cc; }}
#{OVERLAY_ID} .headline {{ font-size: 17px; font-weight: 600; margin-top: 2px; }}
#{OVERLAY_ID} .detail {{ margin-top: 3px; }}
#{OVERLAY_ID} ol {{ margin: 8px 0 0; padding-left: 0; list-style: none; font-size: 12px; color: #aab2bd; }}
#{OVERLAY_ID} li.now {{ color: #ffffff; font-weight: 600; }}
#{OVERLAY_ID} .legend {{ margin-top: 6px; font-size: 12px; color: #c9cfd8; }}
"""

_SCRIPT = """
(function () {
  const box = document.getElementById("%(id)s");
  const entries = JSON.parse(box.getAttribute("data-entries"));
  const colors = JSON.parse(box.getAttribute("data-colors"));
  const headline = box.querySelector(".headline"), detail = box.querySelector(".detail");
  const items = box.querySelectorAll("li");
  let shown = -1;
  function tick() {
    let t = Infinity;  // no animation: the last caption
    try { if (viewer.animator.duration > 0) { t = viewer.animator.time; } } catch (e) {}
    let index = 0;
    entries.forEach((entry, k) => { if (entry.t <= t + 1e-6) { index = k; } });
    if (index !== shown && entries.length) {
      shown = index;
      headline.textContent = entries[index].headline;
      detail.textContent = entries[index].detail;
      box.style.borderLeftColor = colors[entries[index].kind] || colors["default"];
      items.forEach((item, k) => item.classList.toggle("now", k === index));
    }
    requestAnimationFrame(tick);
  }
  tick();
})();
"""


def overlay_html(narration: Narration) -> str:
    """The caption box (with its style and script) for a Meshcat page."""
    escape = html_lib.escape
    entries = narration.to_json()
    last = entries[-1] if entries else {"headline": "", "detail": "", "kind": "default"}
    # The timeline: every headline (or, when the headline stays, the new detail), and the detail of
    # the outcomes (a refusal's reason, a completion).
    items = []
    for index, entry in enumerate(entries):
        same = index > 0 and entries[index - 1]["headline"] == entry["headline"]
        text = f"&emsp;{escape(entry['detail'])}" if same else escape(entry["headline"])
        if entry["detail"] and entry["kind"] in OUTCOMES and not same:
            text += f"<br>&emsp;{escape(entry['detail'])}"
        items.append(f'<li data-t="{entry["t"]:.2f}">{entry["t"]:5.1f} s &nbsp;{text}</li>')
    items = "".join(items)
    legend = "".join(f"<div>{escape(line)}</div>" for line in narration.legend)
    return (
        f"<style>{_STYLE}</style>\n"
        f'<div id="{OVERLAY_ID}" data-entries="{escape(json.dumps(entries))}" data-colors="{escape(json.dumps(KIND_COLORS))}">'
        f'<div class="title">{escape(narration.title)}</div>'
        f'<div class="headline">{escape(last["headline"])}</div><div class="detail">{escape(last["detail"])}</div>'
        f"<ol>{items}</ol>" + (f'<div class="legend">{legend}</div>' if legend else "") + "</div>\n"
        f"<script>{_SCRIPT % {'id': OVERLAY_ID}}</script>\n"
    )


def with_overlay(page: str, narration: Narration) -> str:
    """``page`` (a ``Meshcat.StaticHtml()``) with the captions of ``narration`` in it."""
    marker = "</body>"
    index = page.rfind(marker)
    if index < 0:
        raise ValueError("with_overlay: the page has no </body> (not a Meshcat StaticHtml page?)")
    return page[:index] + overlay_html(narration) + page[index:]


def iframe(page: str, *, height: int = 520) -> str:
    """An ``<iframe srcdoc>`` holding ``page``, for ``IPython.display.HTML`` in a notebook (not
    sandboxed: a sandboxed frame has an opaque origin, and Meshcat's page then cannot load its
    embedded scene)."""
    return (
        f'<div class="sct-drake-scene"><iframe srcdoc="{html_lib.escape(page, quote=True)}" '
        f'style="width: 100%; height: {int(height)}px; border: 0"></iframe></div>'
    )
