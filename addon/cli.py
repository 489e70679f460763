"""radiosity-bake: bake a .blend file's radiosity from the command line (batch baking).

    radiosity-bake INPUT.blend [--target vertex|lightmap|both]
                   [--quality draft|medium|high|reference]
                   [--texel-density N] [--lightmap-content radiance|irradiance|indirect]
                   [--lightmap-atlas shared|object] [--back-texels]
                   [--output DIR] [--save-blend PATH] [--enable-scripts]

Three ways to run it, one code path:
- the console script of the project's environment (`.venv/bin/radiosity-bake`), which drives
  the bpy module: this file is then `radiosity_baker.cli`;
- a real Blender with the extension enabled:
      blender --background --disable-autoexec INPUT.blend --python-exit-code 1 \
          --python-expr "import sys, bl_ext.user_default.radiosity_baker.cli as c; sys.exit(c.main())" \
          -- [options]
- a real Blender and this file of a source checkout (or of an unpacked extension):
      blender --background --disable-autoexec INPUT.blend --python-exit-code 1 \
          --python addon/cli.py -- [options]
Inside Blender the arguments are those after `--`, and INPUT may be left out: the file that
Blender opened is baked.

Exit status: 0 baked and saved; 2 bad arguments; 1 any other failure, reported as one line
`radiosity-bake: error: <cause>` on stderr, never a traceback (set RADIOSITY_BAKE_DEBUG=1 to
see the traceback of an unexpected error).

Opening a .blend never runs the Python scripts embedded in it (`use_scripts=False`) unless
--enable-scripts is given: batch baking must be safe on files from others.
"""
from __future__ import annotations

import argparse
import contextlib
import importlib
import importlib.util
import os
import re
import signal
import sys
import tempfile
import time

PROG = "radiosity-bake"
PACKAGE = "radiosity_baker"  # the extension id (blender_manifest.toml)


def _load_defaults():
    """addon/defaults.py, the settings the panel shares: from this package, or (run as a script)
    from the file beside this one."""
    if __package__:
        return importlib.import_module(__package__ + ".defaults")
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "defaults.py")
    spec = importlib.util.spec_from_file_location(PACKAGE + "_defaults", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


DEFAULTS = _load_defaults()
QUALITIES = DEFAULTS.QUALITIES
TARGETS = tuple(t.lower() for t in DEFAULTS.TARGETS)
CONTENTS = DEFAULTS.CONTENTS
ATLAS_MODES = DEFAULTS.ATLAS_MODES

# First bytes of a .blend: plain, gzip-compressed (Blender < 3.0) or zstd-compressed (3.0+).
BLEND_MAGIC = (b"BLENDER", b"\x1f\x8b", b"\x28\xb5\x2f\xfd")


class CliError(Exception):
    """A failure the user can act on; str() is one line."""


# ----------------------------------------------------------------------------- arguments

def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Bake radiosity (diffuse global illumination) into a .blend file's meshes.",
        epilog="Files go directly into --output: the baked .blend (unless --save-blend says "
               "otherwise), a report, and lightmap images when the target asks for them.",
    )
    parser.add_argument("input", metavar="INPUT.blend", nargs="?",
                        help="the .blend file to bake (inside Blender: defaults to the open file)")
    d = DEFAULTS
    parser.add_argument("--target", choices=TARGETS, default=d.TARGET.lower(),
                        help="what the bake writes: the 'Radiosity' colour attribute (vertex), linear EXR "
                             "lightmaps in DIR on each mesh's RadiosityUV map (lightmap; see --lightmap-atlas) "
                             f"or both (default: {d.TARGET.lower()}, as the panel's)")
    parser.add_argument("--quality", choices=QUALITIES, default=d.QUALITY,
                        help=f"quality preset (default: {d.QUALITY})")
    parser.add_argument("--texel-density", metavar="N", type=_positive_float, default=d.TEXEL_DENSITY,
                        help=f"lightmap texels per scene unit (default: {d.TEXEL_DENSITY:g}; objects with their "
                             "own density keep it)")
    parser.add_argument("--lightmap-content", choices=CONTENTS, default=d.LIGHTMAP_CONTENT,
                        help="what lightmap texels hold: outgoing radiance, irradiance (no albedo) or "
                             f"indirect light only (default: {d.LIGHTMAP_CONTENT})")
    parser.add_argument("--lightmap-atlas", choices=ATLAS_MODES, default=d.LIGHTMAP_ATLAS,
                        help="shared: objects share a few power-of-two images at one texel density, "
                             "<scene>_lightmap_<n>.exr; object: one image per object, <object>_radiosity.exr "
                             f"(more files, more wasted space) (default: {d.LIGHTMAP_ATLAS})")
    parser.add_argument("--back-texels", action="store_true",
                        help="give every two-sided mesh back texels of its own (as many texels again); "
                             "without it, only the objects whose Back Texels is set get them")
    parser.add_argument("--output", metavar="DIR",
                        help="folder for the results (default: <name>_radiosity beside the input)")
    parser.add_argument("--save-blend", metavar="PATH",
                        help="where to save the baked .blend (default: DIR/<name>.blend)")
    parser.add_argument("--enable-scripts", action="store_true",
                        help="let the .blend's embedded Python scripts run (off by default: unsafe)")
    return parser


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive number: {text!r}")
    return value


def blender_argv() -> list[str]:
    """The arguments meant for us: those after `--` inside Blender, else sys.argv[1:]."""
    if "--" in sys.argv:
        return sys.argv[sys.argv.index("--") + 1:]
    return [] if running_in_blender() else sys.argv[1:]


def running_in_blender() -> bool:
    """True inside a Blender executable (not the bpy module)."""
    bpy = sys.modules.get("bpy")
    return bool(bpy is not None and getattr(bpy.app, "binary_path", ""))


# ----------------------------------------------------------------------------- checks

def check_input(path: str) -> str:
    path = os.path.abspath(os.path.expanduser(path))
    if not os.path.exists(path):
        raise CliError(f"no such file: {path}")
    if os.path.isdir(path):
        raise CliError(f"is a folder, not a .blend file: {path}")
    try:
        with open(path, "rb") as fh:
            head = fh.read(8)
    except OSError as ex:
        raise CliError(f"cannot read {path}: {ex.strerror or ex}") from None
    if not head.startswith(BLEND_MAGIC):
        raise CliError(f"not a .blend file: {path}")
    return path


def check_writable_folder(folder: str) -> str:
    """Create the folder if needed and prove a file can be written in it."""
    folder = os.path.abspath(os.path.expanduser(folder))
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise CliError(f"cannot write to output folder {folder}: it is a file")
    try:
        os.makedirs(folder, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as ex:
        raise CliError(f"cannot write to output folder {folder}: {ex.strerror or ex}") from None
    return folder


def check_writable_file(path: str) -> str:
    path = os.path.abspath(os.path.expanduser(path))
    if os.path.isdir(path):
        raise CliError(f"cannot write {path}: is a folder")
    parent = os.path.dirname(path)
    if not os.path.isdir(parent):
        raise CliError(f"cannot write {path}: no folder {parent}")
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as ex:
        raise CliError(f"cannot write {path}: {ex.strerror or ex}") from None
    return path


def blender_message(ex: Exception, path: str) -> str:
    """Blender's report text as one line, without its 'Error:' prefix and repeated path."""
    text = " ".join(str(ex).split())
    text = re.sub(r"^(Error|Warning):\s*", "", text)
    if path in text and ": " in text:
        text = text.rsplit(": ", 1)[1]
    return text or type(ex).__name__


@contextlib.contextmanager
def quiet_stdout():
    """Silence what Blender's C code prints on stdout ('Read blend: ...', 'Info: Saved')."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


# ----------------------------------------------------------------------------- the add-on

def addon_package():
    """The add-on package, registered: this file's own package when imported as a module, an
    enabled extension, or (run as a script) the folder this file is in."""
    if __package__:
        pkg = importlib.import_module(__package__)
        return pkg, _ensure_registered(pkg)
    for name, module in list(sys.modules.items()):
        if re.fullmatch(r"bl_ext\.[^.]+\." + PACKAGE, name):
            return module, False  # enabled by Blender: registered already
    here = os.path.dirname(os.path.abspath(__file__))
    parent = os.path.dirname(here)
    if not os.path.isdir(os.path.join(here, "radiosity_core")) and \
            os.path.isdir(os.path.join(parent, "radiosity_core")) and parent not in sys.path:
        sys.path.append(parent)  # a source checkout: the core is the top-level package beside addon/
    if PACKAGE in sys.modules:
        pkg = sys.modules[PACKAGE]
    else:
        spec = importlib.util.spec_from_file_location(
            PACKAGE, os.path.join(here, "__init__.py"), submodule_search_locations=[here])
        pkg = importlib.util.module_from_spec(spec)
        sys.modules[PACKAGE] = pkg
        spec.loader.exec_module(pkg)
    return pkg, _ensure_registered(pkg)


def _ensure_registered(pkg) -> bool:
    import bpy
    if hasattr(bpy.types.Scene, "radiosity"):
        return False
    pkg.register()
    return True


# ----------------------------------------------------------------------------- progress

class Progress:
    """One line on stderr, rewritten in place; returns False once the user pressed Ctrl+C."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self.interval = 0.1 if self.tty else 1.0
        self.last = -1e9
        self.width = 0
        self.cancel = False
        self.start = time.monotonic()

    def __call__(self, fraction: float, message: str = "") -> bool:
        now = time.monotonic()
        if now - self.last >= self.interval or fraction >= 1.0:
            self.last = now
            fraction = min(max(float(fraction), 0.0), 1.0)
            line = f"{PROG}: {fraction * 100:5.1f}%  {now - self.start:6.1f} s  {message}".rstrip()
            columns = 200
            if self.tty:
                with contextlib.suppress(OSError):
                    columns = os.get_terminal_size(self.stream.fileno()).columns
            line = line[:max(columns - 1, 20)]
            self.stream.write("\r" + line + " " * max(self.width - len(line), 0))
            self.stream.flush()
            self.width = len(line)
        return not self.cancel

    def end(self):
        if self.width:
            self.stream.write("\n")
            self.stream.flush()
            self.width = 0


@contextlib.contextmanager
def ctrl_c_cancels(progress: Progress):
    """Ctrl+C asks the solver to stop (at its next step) instead of killing the process."""
    def handler(_sig, _frame):
        progress.cancel = True
    try:
        previous = signal.signal(signal.SIGINT, handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


# ----------------------------------------------------------------------------- main

def bake_file(args: argparse.Namespace) -> list[str]:
    """Open, bake and save; returns the summary lines. Raises CliError."""
    import bpy

    if args.input:
        source = check_input(args.input)
    elif bpy.data.filepath:
        source = bpy.data.filepath
    else:
        raise CliError("no INPUT.blend given and no file open")
    stem = os.path.splitext(os.path.basename(source))[0]
    output = os.path.abspath(os.path.expanduser(
        args.output or os.path.join(os.path.dirname(source), stem + "_radiosity")))
    created = not os.path.lexists(output)
    pkg, registered_here = None, False
    try:
        check_writable_folder(output)
        save_blend = check_writable_file(args.save_blend or os.path.join(output, stem + ".blend"))
        if save_blend == source and not args.save_blend:
            raise CliError(f"the baked file would overwrite the input {source}: choose --output or --save-blend")
        pkg, registered_here = addon_package()
        return _bake_and_save(args, pkg, source, output, save_blend, stem)
    except BaseException:
        if created:  # a failed bake leaves no empty output folder behind
            with contextlib.suppress(OSError):
                os.rmdir(output)
        raise
    finally:
        if registered_here:
            with contextlib.suppress(Exception):
                pkg.unregister()


def _print_lines(lines):
    for line in lines:
        print(line, flush=True)


def _bake_and_save(args, pkg, source, output, save_blend, stem) -> list[str]:
    import bpy

    in_blender = running_in_blender()
    bake = importlib.import_module(pkg.__name__ + ".bake")

    if not (in_blender and bpy.data.filepath and os.path.samefile(bpy.data.filepath, source)):
        try:
            with quiet_stdout():
                bpy.ops.wm.open_mainfile(filepath=source, load_ui=False, use_scripts=args.enable_scripts)
        except RuntimeError as ex:
            raise CliError(f"cannot read {source}: {blender_message(ex, source)}") from None
    scene = bpy.context.scene

    progress = Progress()
    try:
        with ctrl_c_cancels(progress):
            report = bake.run_bake(scene, quality=args.quality, target=args.target.upper(),
                                   progress=progress, lightmap_dir=output, texel_density=args.texel_density,
                                   lightmap_content=args.lightmap_content, lightmap_atlas=args.lightmap_atlas,
                                   back_texels=True if args.back_texels else None, on_plan=_print_lines,
                                   keep_partial=False)   # a cancelled bake is not saved: write nothing
    except bake.BakeError as ex:
        raise CliError(str(ex)) from None
    finally:
        progress.end()
    lines = [str(line) for line in report.lines]
    if report.cancelled:
        raise CliError("cancelled: nothing saved")
    if not report.ok:
        raise CliError("the bake did not finish: " + (lines[-1] if lines else "no reason given"))

    try:
        with quiet_stdout():
            bpy.ops.wm.save_as_mainfile(filepath=save_blend, copy=True)
    except RuntimeError as ex:
        raise CliError(f"cannot write {save_blend}: {blender_message(ex, save_blend)}") from None
    report_path = os.path.join(output, stem + "_report.txt")
    try:
        with open(report_path, "w", encoding="utf-8") as fh:
            head = [f"input: {source}", f"quality: {args.quality}", f"target: {args.target}"]
            if args.target != "vertex":
                head += [f"texel density: {args.texel_density:g}", f"lightmap content: {args.lightmap_content}",
                         f"lightmap atlas: {args.lightmap_atlas}",
                         f"back texels: {'every two-sided mesh' if args.back_texels else 'objects that ask'}"]
            fh.write("\n".join([*head, *lines, ""]))
    except OSError as ex:
        raise CliError(f"cannot write {report_path}: {ex.strerror or ex}") from None
    return [*lines, f"baked in {report.seconds:.1f} s: {save_blend}", f"report: {report_path}"]


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(blender_argv() if argv is None else argv)  # exits 2 on bad arguments
    if not args.input and not running_in_blender():
        parser.error("the following arguments are required: INPUT.blend")
    if args.save_blend and not args.save_blend.lower().endswith(".blend"):
        parser.error(f"--save-blend {args.save_blend}: the name must end in .blend")
    try:
        summary = bake_file(args)
    except CliError as ex:
        print(f"{PROG}: error: {ex}", file=sys.stderr, flush=True)
        return 1
    except KeyboardInterrupt:
        print(f"\n{PROG}: error: interrupted", file=sys.stderr, flush=True)
        return 1
    except Exception as ex:  # noqa: BLE001  (a user never sees a traceback)
        if os.environ.get("RADIOSITY_BAKE_DEBUG"):
            import traceback
            traceback.print_exc()
        detail = " ".join(str(ex).split()) or "no message"
        print(f"{PROG}: error: unexpected {type(ex).__name__}: {detail} "
              f"(RADIOSITY_BAKE_DEBUG=1 shows the traceback)", file=sys.stderr, flush=True)
        return 1
    _print_lines(summary)
    return 0


def console_main() -> None:
    """The `radiosity-bake` console script: main(), then end the process without Python's
    teardown, which crashes in bpy 4.2's module (SIGSEGV) once the add-on's properties were
    registered. Everything is written and closed by then."""
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    sys.exit(main())
