"""`pipeless dashboard JOURNAL_OR_REPORT_DIR`: replay a finished or interrupted run in the
browser (time slider, play speed). Live runs use `pipeless run --dashboard [HOST:]PORT`."""

from __future__ import annotations

import click

from .common import bad_input, output_file


@click.command("dashboard")
@click.argument("path", type=click.Path())
@click.option("--bind", default="127.0.0.1:8765", show_default=True, metavar="[HOST:]PORT",
              help="Where to serve the page (port 0: any free port).")
@click.option("--html", "html_out", type=click.Path(dir_okay=False), default=None,
              help="Instead of serving, write the replay as one self-contained HTML file.")
def dashboard_cmd(path, bind, html_out) -> None:
    """Replay the run recorded in PATH (a journal, or a report directory with journal.jsonl)
    in the dashboard page: plant map, AGV cards, Gantt, station states and the journal at
    any moment of the run. Serves until Ctrl-C."""
    from ..dashboard import BindError, ReplayError, load_replay, parse_bind, serve_replay, write_replay_page

    output_file(html_out, "--html")
    try:
        if html_out:
            out = write_replay_page(load_replay(path), html_out)
            click.echo(f"replay: {out}")
            return
        host, port = parse_bind(bind, "--bind")
        server = serve_replay(path, host, port)
    except (ReplayError, BindError) as exc:
        bad_input(str(exc))
    click.echo(f"replay of {path}: {server.url}  (Ctrl-C ends)", err=True)
    try:
        server.wait()   # Ctrl-C ends it: exit 130 by the rule
    finally:
        server.close(linger_s=0.0)


COMMANDS = [dashboard_cmd]
