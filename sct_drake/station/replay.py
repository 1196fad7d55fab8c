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
#: Colour of the caption's mode badge and border per caption kind (no red: red is what the scene
#: highlights, the bodies of a reason; REFUSED and PAUSED each have their own).
KIND_COLORS = {
    "default": "#9aa4b2",
    "checking": "#8ecae6",
    "active": "#4ea3ff",
    "refused": "#ff7b00",
    "completed": "#3ecf6e",
    "aborted": "#c9a0ff",
    "paused": "#ffd60a",
    "guiding": "#2ed3e6",
    "walls": "#ff4d6d",
}
#: How to scrub a replay (Meshcat's own controls).
SCRUB_HELP = "to scrub: Open Controls (top right) > Animations > default: play, pause, reset and the time slider"


@dataclass(frozen=True)
class Entry:
    time_s: float
    caption: Caption
    rechecks: int | None = None  # re-checks done so far when the caption came (status["rechecks"]["count"])


@dataclass
class Narration:
    """Captions over time; ``title`` heads the box, ``legend`` explains what is drawn."""

    title: str = ""
    legend: list[str] = field(default_factory=list)
    entries: list[Entry] = field(default_factory=list)
    _last_time: float = 0.0
    _task: str | None = None
    _rechecks: int | None = None

    def say(self, time_s: float, caption: Caption, *, rechecks: int | None = None) -> None:
        """Adds ``caption`` from ``time_s`` on (nothing if it is the current one)."""
        if not self.entries or self.entries[-1].caption != caption:
            time_s = max(float(time_s), self.entries[-1].time_s if self.entries else 0.0)
            self.entries.append(Entry(time_s, caption, rechecks))

    def observe(self, time_s: float, status: dict, handles=None, *, plan: dict | None = None, control_mode: str | None = None) -> Caption:
        """The caption of the state machine's ``status`` at check time ``time_s``. A change is dated
        at the previous check (it happened in between, and the replay shows it from there)."""
        if status.get("task"):
            self._task = status["task"]
        caption = describe_status(status, handles, task=self._task, plan=plan, control_mode=control_mode)
        self._rechecks = (status.get("rechecks") or {}).get("count", self._rechecks)
        self.say(self._last_time, caption, rechecks=self._rechecks)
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

    def timeline(self) -> list[dict]:
        """The list under the caption: ``{first, last, text}`` rows over the entries ``first..last``.
        A run of PAUSED captions (the reason's distance changes at every re-check) is one row:
        "1.1-7.4 s PAUSED: 11 re-checks failed, the forearm"."""
        rows, entries, index = [], self.entries, 0
        while index < len(entries):
            entry, last = entries[index], index
            if entry.caption.kind == "paused":
                while last + 1 < len(entries) and entries[last + 1].caption.kind == "paused":
                    last += 1
                rows.append({"first": index, "last": last, "text": _paused_row(entries, index, last, self._rechecks)})
            else:
                same = index > 0 and entries[index - 1].caption.headline == entry.caption.headline
                text = f"{entry.time_s:5.1f} s  " + (f"   {entry.caption.detail}" if same else entry.caption.headline)
                if entry.caption.detail and entry.caption.kind in OUTCOMES and not same:
                    text += f"\n      {entry.caption.detail}"
                rows.append({"first": index, "last": index, "text": text})
            index = last + 1
        return rows


def _paused_row(entries: list[Entry], first: int, last: int, rechecks_now: int | None) -> str:
    """One row for the PAUSED captions ``first..last``: the span, the re-checks that failed (the
    count when the pause began to the count when it ended, if the status had them) and the obstacles."""
    start = entries[first]
    after = entries[last + 1] if last + 1 < len(entries) else None
    span = f"{start.time_s:.1f}-{after.time_s:.1f} s" if after is not None else f"{start.time_s:.1f} s on"
    end_count = after.rechecks if after is not None else (rechecks_now + 1 if rechecks_now is not None else None)
    failed = end_count - start.rechecks if start.rechecks is not None and end_count is not None else None
    abouts = list(dict.fromkeys(entry.caption.about for entry in entries[first : last + 1] if entry.caption.about))
    what = f"{failed} re-check{'' if failed == 1 else 's'} failed" if failed is not None else "re-checks failed"
    return f"{span} PAUSED: {what}" + (f", {' and '.join(abouts)}" if abouts else "")


_STYLE = f"""
#{OVERLAY_ID} {{ position: fixed; left: 12px; top: 12px; max-width: 500px; max-height: calc(100vh - 40px); z-index: 10;
  padding: 10px 14px; background: rgba(22, 24, 30, 0.84); color: #f4f4f4; border-left: 6px solid #9aa4b2; border-radius: 6px;
  font: 14px/1.35 system-ui, -apple-system, "Segoe UI", sans-serif; pointer-events: none; box-sizing: border-box; }}
#{OVERLAY_ID}.live {{ top: 56px; }}  /* below the live page's frame-rate panel */
#{OVERLAY_ID} .title {{ font-size: 12px; color: #b8c0cc; }}
#{OVERLAY_ID} .headline {{ font-size: 17px; font-weight: 600; margin-top: 2px; }}
#{OVERLAY_ID} .badge {{ display: inline-block; padding: 1px 8px; margin-right: 6px; border-radius: 4px; color: #111;
  background: #9aa4b2; font-weight: 700; }}
#{OVERLAY_ID} .detail {{ margin-top: 3px; }}
#{OVERLAY_ID} .extra {{ margin-top: 3px; color: #ffd60a; }}
#{OVERLAY_ID} ol {{ margin: 8px 0 0; padding-left: 0; list-style: none; font-size: 12px; color: #aab2bd; max-height: 22vh;
  overflow-y: auto; pointer-events: auto; white-space: pre-wrap; }}
#{OVERLAY_ID} li.now {{ color: #ffffff; font-weight: 600; }}
#{OVERLAY_ID} .legend, #{OVERLAY_ID} .help {{ margin-top: 6px; font-size: 12px; color: #c9cfd8; }}
#{OVERLAY_ID} .help {{ color: #9fb3c8; }}
"""

_SCRIPT = """
(function () {
  const box = document.getElementById("%(id)s");
  let entries = JSON.parse(box.getAttribute("data-entries"));
  let rows = JSON.parse(box.getAttribute("data-rows"));
  const colors = JSON.parse(box.getAttribute("data-colors"));
  const live = box.getAttribute("data-live");
  let start = parseFloat(box.getAttribute("data-start"));
  const hash = /[#&]t=([0-9.]+)/.exec(window.location.hash);
  if (hash) { start = parseFloat(hash[1]); }
  const headline = box.querySelector(".headline"), detail = box.querySelector(".detail");
  const extra = box.querySelector(".extra"), list = box.querySelector("ol");
  let shown = -1, seeked = isNaN(start);
  function show(entry) {
    const colon = entry.headline.indexOf(":");
    const mode = colon > 0 ? entry.headline.slice(0, colon) : "";
    headline.textContent = "";
    if (mode && mode === mode.toUpperCase()) {
      const badge = document.createElement("span");
      badge.className = "badge";
      badge.textContent = mode;
      badge.style.background = colors[entry.kind] || colors["default"];
      headline.appendChild(badge);
      headline.appendChild(document.createTextNode(entry.headline.slice(colon + 1).trim()));
    } else {
      headline.textContent = entry.headline;
    }
    detail.textContent = entry.detail;
    box.style.borderLeftColor = colors[entry.kind] || colors["default"];
  }
  function fill() {
    list.textContent = "";
    rows.forEach((row) => {
      const item = document.createElement("li");
      item.textContent = row.text;
      item.setAttribute("data-first", row.first);
      item.setAttribute("data-last", row.last);
      list.appendChild(item);
    });
  }
  function mark(index) {
    list.querySelectorAll("li").forEach((item) => {
      const now = +item.getAttribute("data-first") <= index && index <= +item.getAttribute("data-last");
      item.classList.toggle("now", now);
      if (now) { list.scrollTop = Math.max(0, item.offsetTop - list.offsetTop - list.clientHeight / 2); }
    });
  }
  function tick() {
    let t = Infinity;  // no animation (or live): the last caption
    try {
      const animator = viewer.animator;
      if (animator.duration > 0) {
        if (!seeked) {  // opened at a moment: paused there
          seeked = true;
          animator.pause();
          animator.seek(start);
          animator.display_progress(start);
        }
        t = animator.time;
      }
    } catch (e) {}
    render(t);
    requestAnimationFrame(tick);
  }
  function render(t) {
    let index = 0;
    entries.forEach((entry, k) => { if (entry.t <= t + 1e-6) { index = k; } });
    if (index !== shown && entries.length) {
      shown = index;
      show(entries[index]);
      mark(index);
    }
  }
  function poll() {  // a live session: its captions come from the gate
    fetch(live + window.location.search, {cache: "no-store"}).then((r) => r.json()).then((data) => {
      entries = data.entries; rows = data.rows; fill(); shown = -1; render(Infinity);
      extra.textContent = data.extra || "";
      extra.style.display = data.extra ? "block" : "none";
    }).catch(() => {}).finally(() => setTimeout(poll, 300));
  }
  fill();
  tick();
  if (live) { poll(); }
})();
"""


def overlay_html(narration: Narration, *, start_s: float | None = None, live_url: str | None = None, help_lines=None) -> str:
    """The caption box (with its style and script) for a Meshcat page. ``start_s``: the replay opens
    paused at this time (a short replay would be over before the page has loaded; ``#t=SECONDS``
    in the page's address does the same); ``live_url``: a live session's captions are fetched from
    there (with the page's query, its token) instead of following an animation; ``help_lines``:
    the lines under the legend (default: how to scrub a replay)."""
    escape = html_lib.escape
    entries = narration.to_json()
    last = entries[-1] if entries else {"headline": "", "detail": "", "kind": "default"}
    legend = "".join(f"<div>{escape(line)}</div>" for line in narration.legend)
    if help_lines is None:
        help_lines = [f"opened paused at {start_s:.2f} s; " + SCRUB_HELP] if start_s is not None else [SCRUB_HELP]
    helps = "".join(f"<div>{escape(line)}</div>" for line in help_lines)
    attributes = {
        "data-entries": json.dumps(entries),
        "data-rows": json.dumps(narration.timeline()),
        "data-colors": json.dumps(KIND_COLORS),
        "data-start": "" if start_s is None else f"{float(start_s):.3f}",
        "data-live": live_url or "",
    }
    attributes = " ".join(f'{name}="{escape(value)}"' for name, value in attributes.items())
    live_class = ' class="live"' if live_url else ""
    return (
        f"<style>{_STYLE}</style>\n"
        f'<div id="{OVERLAY_ID}"{live_class} {attributes}>'
        f'<div class="title">{escape(narration.title)}</div>'
        f'<div class="headline">{escape(last["headline"])}</div><div class="detail">{escape(last["detail"])}</div>'
        '<div class="extra" style="display: none"></div>'
        "<ol></ol>" + (f'<div class="legend">{legend}</div>' if legend else "") + (f'<div class="help">{helps}</div>' if helps else "") + "</div>\n"
        f"<script>{_SCRIPT % {'id': OVERLAY_ID}}</script>\n"
    )


def with_overlay(page: str, narration: Narration, **options) -> str:
    """``page`` (a ``Meshcat.StaticHtml()``, or Drake's live page) with the captions of ``narration``
    in it (``options``: those of :func:`overlay_html`)."""
    marker = "</body>"
    index = page.rfind(marker)
    if index < 0:
        raise ValueError("with_overlay: the page has no </body> (not a Meshcat StaticHtml page?)")
    return page[:index] + overlay_html(narration, **options) + page[index:]


def iframe(page: str, *, height: int = 520) -> str:
    """An ``<iframe srcdoc>`` holding ``page``, for ``IPython.display.HTML`` in a notebook (not
    sandboxed: a sandboxed frame has an opaque origin, and Meshcat's page then cannot load its
    embedded scene)."""
    return (
        f'<div class="sct-drake-scene"><iframe srcdoc="{html_lib.escape(page, quote=True)}" '
        f'style="width: 100%; height: {int(height)}px; border: 0"></iframe></div>'
    )
