"""The `pipeless` command line. It only parses arguments and calls the stage packages.

Each command group lives in pipeless/commands/<group>.py as thin click commands that
delegate to plain, typed functions (which double as the scripting API). This file only
assembles them.
"""

from __future__ import annotations

import importlib
import math
import os
import sys
import traceback

import click

from . import __version__
from .commands.common import (EXIT_BAD_INPUT, EXIT_CODES_HELP, EXIT_FAILED, EXIT_INTERRUPTED,
                              EXIT_UNREACHABLE, CommandFailed)

# Command modules, each exposing a click command or group named like the module's `COMMAND`
# attribute.
_COMMAND_MODULES = [
    "agv",        # pipeless agv info|drive|move|turn|dock|undock|telemetry URI
    "sim",        # pipeless sim serve --pty
    "calibrate",  # pipeless calibrate IMAGES...
    "locate",     # pipeless locate FRAME...
    "plan",       # pipeless plan / pipeless schedule
    "run",        # pipeless run RECIPE
    "stop",       # pipeless stop --plant PLANT: STOP to every AGV (through a running run)
    "bench",      # pipeless bench odometry|vision|plan|run|firmware
    "vda5050",    # pipeless vda5050 vehicle|dock: VDA 5050 over MQTT
    "dashboard",  # pipeless dashboard JOURNAL_OR_REPORT_DIR (replay in the browser)
]


# Where every error the stage packages raise lands in the exit-code rule, by class name (the
# first match along the exception's class hierarchy wins), so commands need not catch them.
#
# Listening is not reaching: an address this host will not listen on (a port someone else
# holds, an address it does not have, a privileged port) is bad input, 2, because the user's
# flag or file chose it (--bind, --dashboard, the link URIs `sim serve --plant` serves) and
# another value fixes it. 3 is for a device, broker or server elsewhere that did not answer
# or refused the connection.
EXIT_CODE_OF_ERROR = {
    # bad input or configuration
    "PlantError": EXIT_BAD_INPUT, "RecipeError": EXIT_BAD_INPUT, "YamlSyntaxError": EXIT_BAD_INPUT,
    "FaultSpecError": EXIT_BAD_INPUT, "JournalError": EXIT_BAD_INPUT, "CameraModelError": EXIT_BAD_INPUT,
    "CalibrationError": EXIT_BAD_INPUT, "SourceError": EXIT_BAD_INPUT, "SpecError": EXIT_BAD_INPUT,
    "TrajectoryError": EXIT_BAD_INPUT, "SimError": EXIT_BAD_INPUT, "FirmwareError": EXIT_BAD_INPUT,
    "AvrSimError": EXIT_BAD_INPUT, "VersionError": EXIT_BAD_INPUT, "ServeError": EXIT_BAD_INPUT,
    "UriError": EXIT_BAD_INPUT, "UriSyntaxError": EXIT_BAD_INPUT, "VdaError": EXIT_BAD_INPUT,
    "KeyFileError": EXIT_BAD_INPUT, "KeyMismatchError": EXIT_BAD_INPUT, "StayerBlocksStation": EXIT_BAD_INPUT,
    # the operation ran and failed
    "ScheduleError": EXIT_FAILED, "RouteError": EXIT_FAILED, "NoPath": EXIT_FAILED, "PlanError": EXIT_FAILED,
    "RunStopped": EXIT_FAILED, "CommandError": EXIT_FAILED, "SessionTimeout": EXIT_FAILED,
    "StationError": EXIT_FAILED, "BenchError": EXIT_FAILED,
    # a device or link could not be reached
    "LinkError": EXIT_UNREACHABLE, "HandshakeError": EXIT_UNREACHABLE, "HardwareError": EXIT_UNREACHABLE,
    "BrokerUnreachable": EXIT_UNREACHABLE,
}


def exit_code_of(exc: BaseException) -> int | None:
    """The rule's exit code for an error a stage package raised; None for a bug."""
    code = getattr(exc, "exit_code", None)
    if isinstance(code, int):
        return code
    for cls in type(exc).__mro__:
        if cls.__name__ in EXIT_CODE_OF_ERROR:
            return EXIT_CODE_OF_ERROR[cls.__name__]
    return None


# A reader that went away (`pipeless ... | head`) ends the command quietly, as it ends a
# standard Unix tool: with the status a shell shows for SIGPIPE and no message.
EXIT_BROKEN_PIPE = 128 + 13


def _quiet_broken_pipe() -> None:
    # Later writes and the interpreter's final flush go nowhere instead of failing again.
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


class _Pipeless(click.Group):
    """The command group that turns every error into one message and the rule's exit code."""

    def main(self, *args, **kwargs):
        try:
            return super().main(*args, **kwargs)
        finally:
            try:  # output still buffered when the reader has gone
                sys.stdout.flush()
            except BrokenPipeError:
                _quiet_broken_pipe()
                sys.exit(EXIT_BROKEN_PIPE)

    # A command's module is imported when the command runs, not at start-up: `pipeless stop`
    # must not wait seconds for OR-Tools and pandas to load (the planning commands' imports)
    # while robots drive. Help and completion list every command, so they import them all.
    def get_command(self, ctx: click.Context, cmd_name: str):
        module = _MODULE_OF_COMMAND.get(cmd_name, cmd_name)
        if module in _COMMAND_MODULES:
            _register(module)
        return super().get_command(ctx, cmd_name)

    def list_commands(self, ctx: click.Context):
        _register_all()
        return super().list_commands(ctx)

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except (click.exceptions.Exit, click.ClickException, click.Abort):
            raise  # click's own: usage errors exit 2, --help 0
        except BrokenPipeError:
            _quiet_broken_pipe()
            sys.exit(EXIT_BROKEN_PIPE)
        except KeyboardInterrupt:
            raise CommandFailed("interrupted", EXIT_INTERRUPTED) from None
        except OSError as exc:  # a file or device the user named
            where = f"{exc.filename}: " if exc.filename else ""
            raise CommandFailed(f"{where}{exc.strerror or exc}", EXIT_BAD_INPUT) from None
        except Exception as exc:
            code = exit_code_of(exc)
            if code is not None:
                # A KeyError's str() is the repr of its key; every other message is kept whole.
                text = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
                raise CommandFailed(text, code) from None
            if os.environ.get("PIPELESS_TRACEBACK"):
                traceback.print_exc()
            raise CommandFailed(f"internal error ({type(exc).__name__}: {exc}); this is a bug in pipeless, "
                                "please report it with the command line (PIPELESS_TRACEBACK=1 prints "
                                "the traceback)", EXIT_FAILED) from None


@click.group(cls=_Pipeless, context_settings={"help_option_names": ["-h", "--help"]}, epilog=EXIT_CODES_HELP)
@click.version_option(__version__, prog_name="pipeless")
def main() -> None:
    """Run a miniature pipeless plant of iRobot Create AGVs, real or simulated.

    Without hardware every command that takes an AGV URI accepts sim://NAME, and
    `pipeless run` runs the whole plant in a simulator that executes the real firmware.
    """


# Commands named otherwise than their module (every other command is its module's name).
_MODULE_OF_COMMAND = {"schedule": "plan"}
_loaded: set[str] = set()


class _FiniteFloat(click.types.FloatParamType):
    """A float option that refuses nan and inf (click takes both, and a nan passes every
    range check: `--time-limit nan` scheduled, `agv turn --angle inf` crashed)."""

    def convert(self, value, param, ctx):
        return _finite(self, super().convert(value, param, ctx), value, param, ctx)


class _FiniteFloatRange(click.FloatRange):
    def convert(self, value, param, ctx):
        return _finite(self, super().convert(value, param, ctx), value, param, ctx)


def _finite(kind: click.ParamType, number, value, param, ctx):
    if isinstance(number, float) and not math.isfinite(number):
        kind.fail(f"{value!r} is not a finite number", param, ctx)
    return number


def _finite_floats(cmd: click.Command) -> None:
    """Every float option and argument of `cmd` (and its subcommands) finite only."""
    for p in cmd.params:
        t = p.type
        if type(t) is click.types.FloatParamType:
            p.type = _FiniteFloat()
        elif type(t) is click.FloatRange:
            p.type = _FiniteFloatRange(t.min, t.max, t.min_open, t.max_open, t.clamp)
    for sub in getattr(cmd, "commands", {}).values():
        _finite_floats(sub)


def _register(name: str) -> None:
    """Import one command module and add its commands (an import error is never skipped)."""
    if name in _loaded:
        return
    module = importlib.import_module(f"pipeless.commands.{name}")
    for cmd in getattr(module, "COMMANDS", ()):
        _finite_floats(cmd)
        main.add_command(cmd)
    _loaded.add(name)


def _register_all() -> None:
    for name in _COMMAND_MODULES:
        _register(name)
