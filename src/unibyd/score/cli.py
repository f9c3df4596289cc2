"""`unibyd score --run DIR` (AS of a trained run) and `unibyd rate serve|export` (the human rating page).

`unibyd score` renders the nominal evaluation trial (unperturbed) of each task as four frames
(`RUN/as/<task>/frame_K.png`), registers them for human rating when `--ratings FILE` is given (and
reads back the scores collected so far), asks the model when a chat API is configured (`--llm-url`
or `$UNIBYD_LLM_URL`), and writes `RUN/as.json`. Run it again after volunteers have rated: the
model's scores of the same checkpoint are kept (`--rescore-model` asks again).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Annotated, Literal

import tyro

from unibyd.rl.load import Which


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


@dataclasses.dataclass
class Score:
    """The Adaptation Score of a trained run: model scores and human ratings of four rollout frames."""

    run_dir: Annotated[Path, tyro.conf.arg(name="run")]
    """The run folder written by `unibyd train`."""
    checkpoint: Which = "last"
    """The policy scored: `last` (the one training ended with) or `best` (`best.pt`)."""
    ratings: Path | None = None
    """The human ratings database (`unibyd rate serve --db FILE`); the run's frames are added to it."""
    llm_url: str | None = None
    """OpenAI-compatible chat API base URL (default `$UNIBYD_LLM_URL`); none: no model scores."""
    llm_model: str | None = None
    """Model name (default `$UNIBYD_LLM_MODEL`, else gemini-2.5-pro)."""
    asks: int = 10
    """Times the model is asked (the paper: 10)."""
    temperature: float = 1.0
    """Sampling temperature of the asks (see `score.model`)."""
    rescore_model: bool = False
    """Ask the model again even where `as.json` holds its scores of this checkpoint."""
    json: bool = False
    """Print the result as JSON."""

    def run(self) -> None:
        import os

        from unibyd.chat import ChatClient
        from unibyd.fileio import atomic_write
        from unibyd.mdp.env import TaskVecEnv
        from unibyd.rl.evaluate import rollout_qpos
        from unibyd.rl.load import load_run
        from unibyd.score.adaptation import AS_FILE, task_entry
        from unibyd.score.frames import render_frames, save_frames
        from unibyd.score.model import model_scores
        from unibyd.score.ratings import RatingStore

        run = load_run(self.run_dir, self.checkpoint)
        old_path = self.run_dir / AS_FILE
        old = json.loads(old_path.read_text()) if old_path.exists() else {}
        reuse = {t["task"]: t for t in old.get("tasks", []) if old.get("epoch") == run.epoch}
        url = self.llm_url or os.environ.get("UNIBYD_LLM_URL")
        client = None
        if url:
            client = dataclasses.replace(ChatClient.from_env(url, self.llm_model), temperature=self.temperature)
        store = RatingStore(self.ratings) if self.ratings is not None else None
        entries = []
        for task in run.tasks:
            qpos, _ = rollout_qpos(run.model, TaskVecEnv([task], 1, run.cfg.env, nthread=1))
            frames = render_frames(task, qpos)
            paths = save_frames(frames, self.run_dir / "as" / _safe(task.name))
            item, human = None, []
            if store is not None:
                label = f"{self.run_dir.resolve()}::{task.name}::epoch{run.epoch}"
                item = store.add_item(label, [p.read_bytes() for p in paths])
                human = store.scores(item)
            prev = reuse.get(task.name, {}).get("model", {})
            if client is not None and (
                self.rescore_model or not prev.get("scores") or prev.get("name") != client.model
            ):
                scores, replies = model_scores(client, frames, self.asks)
                name = client.model
            else:
                scores, replies, name = list(prev.get("scores", [])), list(prev.get("replies", [])), prev.get("name")
            entries.append(task_entry(task.name, item, [str(p) for p in paths], name, scores, replies, human))
        values = [e["AS"] for e in entries if e["AS"] is not None]
        summary = {"run": str(self.run_dir), "epoch": run.epoch, "tasks": entries,
                   "AS": sum(values) / len(values) if values else None}  # fmt: skip
        atomic_write(old_path, json.dumps(summary, indent=1).encode())
        if self.json:
            print(json.dumps(summary, indent=1))
            return
        for e in entries:
            m, h = e["model"], e["human"]
            model = (
                f"{len(m['scores'])} scores of {m['name']} (mean {m['mean']:.2f})" if m["scores"] else "no model scores"
            )
            human = f"{h['raters']} human scores (mean {h['mean']:.2f})" if h["scores"] else "no human scores"
            value = "missing" if e["AS"] is None else f"{e['AS']:.2f}"
            print(f"{e['task']}: AS {value} ({model}, {human}); frames in {Path(e['frames'][0]).parent}")
        if not values:
            print("AS is missing: give a chat API (--llm-url or UNIBYD_LLM_URL) and/or collect ratings "
                  "(--ratings FILE, then `unibyd rate serve --db FILE`)")  # fmt: skip


@dataclasses.dataclass
class RateServe:
    """Serve the human rating page for the items in a ratings database."""

    db: Path
    """The ratings database (items are added by `unibyd score --ratings FILE`)."""
    host: str = "127.0.0.1"
    """Interface to listen on (0.0.0.0: every machine that reaches this one)."""
    port: int = 8765
    """TCP port of the page (0: any free one, printed)."""

    def run(self) -> None:
        from unibyd.score.page import make_server
        from unibyd.score.ratings import RatingStore

        store = RatingStore(self.db)
        server = make_server(store, self.host, self.port)
        print(f"rating {len(store.items())} sequences at http://{self.host}:{server.server_address[1]}/ (Ctrl-C stops)")
        try:
            server.serve_forever()
        except KeyboardInterrupt:
            pass
        finally:
            server.server_close()


@dataclasses.dataclass
class RateExport:
    """Export every rating (item, run label, rater, score, time) as CSV or JSON."""

    db: Path
    """The ratings database."""
    out: Path | None = None
    """File to write (format from its suffix); none: print CSV."""
    format: Literal["csv", "json"] | None = None
    """Override the format."""

    def run(self) -> None:
        from unibyd.fileio import atomic_write
        from unibyd.score.ratings import RatingStore

        fmt = self.format or ("json" if self.out is not None and self.out.suffix == ".json" else "csv")
        text = RatingStore(self.db).export_text(fmt)
        if self.out is None:
            print(text, end="")
        else:
            atomic_write(self.out, text.encode())
            print(f"{self.out}: {len(RatingStore(self.db).export())} ratings")


@dataclasses.dataclass
class Rate:
    """Human ratings for the Adaptation Score: serve the rating page, or export the ratings."""

    cmd: Annotated[RateServe, tyro.conf.subcommand("serve")] | Annotated[RateExport, tyro.conf.subcommand("export")]

    def run(self) -> None:
        self.cmd.run()
