"""Camera calibration from checkerboard views: detection, model fitting, held-out scoring,
coverage and the report figure.

* Detection: OpenCV's classic detector with sub-pixel refinement (it finds 22 of the 24 real
  GoPro views, the SB detector 20), the SB detector as a fallback. `board` counts INNER
  corners (columns × rows), e.g. 15x9 for a board of 16 × 10 squares.
* Models: pinhole (plumb-bob, 5 coefficients), rational (8) and fisheye (4). cv2.fisheye is
  started from a focal-length guess with RECOMPUTE_EXTRINSIC + FIX_SKEW + USE_INTRINSIC_GUESS
  (FACTS.md), retried from other guesses if it throws or diverges.
* Held-out: about a quarter of the views are left out of a training fit and scored with
  intrinsics fixed (pose solved per view); `auto` keeps the model with the lowest held-out
  error (FACTS.md: judge on held-out views, not training RMS). The saved model is then refit
  on all views.
* Views whose own reprojection error is far above the rest are dropped with a reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from .camera import CameraModel

MIN_VIEWS = 4
TERM = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-7)
COVERAGE_GRID = (20, 15)


class CalibrationError(ValueError):
    """Calibration cannot produce a model; the message says why (and which files)."""


@dataclass
class BoardView:
    file: str
    corners: np.ndarray  # N×1×2 float32, detector order
    size: tuple[int, int]  # (width, height)
    sharpness: float  # variance of the Laplacian: low means blurred


@dataclass
class Rejected:
    file: str
    reason: str
    unreadable: bool = False  # the file itself is bad (vs. a readable view that cannot be used)


@dataclass
class ModelFit:
    model: str
    K: np.ndarray
    dist: np.ndarray
    rms_px: float
    per_view_px: list[float]
    rvecs: list
    tvecs: list


@dataclass
class CalibrationResult:
    camera: CameraModel
    model: str
    rms_px: float
    heldout_rms_px: float
    views_used: int
    views_rejected: list[Rejected]
    coverage: float
    per_view: list[dict]  # {file, error_px, heldout}
    candidates: dict = field(default_factory=dict)  # model → {rms_px, heldout_rms_px} or {error}
    coverage_map: np.ndarray | None = None
    views: list[BoardView] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def summary(self) -> dict:
        """The JSON document `pipeless calibrate --json` prints."""
        return {
            "model": self.model,
            "rms_px": round(self.rms_px, 4),
            "heldout_rms_px": round(self.heldout_rms_px, 4),
            "views_used": self.views_used,
            "views_rejected": [{"file": r.file, "reason": r.reason} for r in self.views_rejected],
            "coverage": round(self.coverage, 4),
            "per_view": self.per_view,
            "candidates": self.candidates,
            "warnings": self.warnings,
            "K": self.camera.K.tolist(),
            "dist": self.camera.dist.tolist(),
        }


def board_object_points(board: tuple[int, int], square_mm: float) -> np.ndarray:
    """Inner-corner coordinates in the board frame (mm, z = 0), in detector order."""
    cols, rows = board
    obj = np.zeros((cols * rows, 3), np.float64)
    obj[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_mm
    return obj


def parse_board(text: str) -> tuple[int, int]:
    """'15x9' → (15, 9) inner corners."""
    try:
        a, b = text.lower().split("x")
        cols, rows = int(a), int(b)
    except ValueError:
        raise CalibrationError(f"--board {text!r}: expected COLSxROWS of inner corners, e.g. 15x9") from None
    if cols < 3 or rows < 3:
        raise CalibrationError(f"--board {text!r}: need at least 3×3 inner corners")
    return cols, rows


def detect_board(path: str | Path, board: tuple[int, int], image: np.ndarray | None = None) -> BoardView | Rejected:
    """Find the board's inner corners in one image (sub-pixel), or say why not."""
    f = str(path)
    gray = image
    if gray is None:
        try:
            data = np.fromfile(f, dtype=np.uint8)
        except OSError as exc:
            return Rejected(f, f"cannot read file: {exc.strerror or exc}", unreadable=True)
        gray = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE) if data.size else None
        if gray is None:
            return Rejected(f, "not a readable image (corrupt or unsupported format)", unreadable=True)
    elif gray.ndim == 3:
        gray = cv2.cvtColor(gray, cv2.COLOR_BGR2GRAY)
    h, w = gray.shape[:2]
    sharp = float(cv2.Laplacian(gray, cv2.CV_64F).var())
    found, corners = cv2.findChessboardCorners(
        gray, board, cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if found:
        # Refinement window from the corner spacing: on the real GoPro set a half-window of
        # ~0.1 square is best (0.30 px); wider ones reach across distorted neighbouring
        # squares (11 px on 60 px squares: 1.2 px RMS).
        c = corners.reshape(-1, 2)
        step = float(np.median(np.hypot(*(c[1:board[0]] - c[:board[0] - 1]).T)))
        win = int(max(2, min(7, round(step * 0.12))))
        corners = cv2.cornerSubPix(gray, corners, (win, win), (-1, -1),
                                   (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 60, 1e-4))
    else:
        found, corners = cv2.findChessboardCornersSB(gray, board, cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
    if not found:
        return Rejected(f, f"board {board[0]}x{board[1]} (inner corners) not found")
    return BoardView(f, corners.astype(np.float32).reshape(-1, 1, 2), (w, h), sharp)


def _errors(model: str, obj, corners, rvec, tvec, K, dist) -> np.ndarray:
    cam = CameraModel(1, 1, K, dist, model)
    uv = cam.project(obj, rvec, tvec)
    return np.sum((uv - corners.reshape(-1, 2)) ** 2, axis=1)


def _focal_guesses(size: tuple[int, int], views: list[BoardView], obj) -> list[float]:
    w, h = size
    guesses = []
    try:
        K0 = cv2.initCameraMatrix2D([obj.astype(np.float32)] * len(views), [v.corners for v in views], size)
        guesses.append(float(K0[0, 0]))
    except cv2.error:
        pass
    # An equidistant lens with ~180° across the diagonal, and a ~90°-wide rectilinear lens.
    guesses += [math.hypot(w, h) / math.pi, w / 2.0, 0.8 * w]
    return [g for g in guesses if np.isfinite(g) and g > 0.1 * w]


def fit_model(model: str, views: list[BoardView], obj: np.ndarray) -> ModelFit:
    """Fit one distortion model to the views (raises CalibrationError if it cannot)."""
    size = views[0].size
    imgs = [v.corners.astype(np.float64) for v in views]
    if model in ("pinhole", "rational"):
        flags = cv2.CALIB_RATIONAL_MODEL if model == "rational" else 0
        try:
            rms, K, dist, rv, tv = cv2.calibrateCamera([obj.astype(np.float32)] * len(views),
                                                       [v.corners for v in views], size, None, None,
                                                       flags=flags, criteria=TERM)
        except cv2.error as exc:
            raise CalibrationError(f"{model} fit failed: {exc.err}") from None
        dist = dist.ravel()[: (8 if model == "rational" else 5)]
    elif model == "fisheye":
        flags = (cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
                 | cv2.fisheye.CALIB_USE_INTRINSIC_GUESS)
        best = None
        for f0 in _focal_guesses(size, views, obj):
            K0 = np.array([[f0, 0, size[0] / 2 - 0.5], [0, f0, size[1] / 2 - 0.5], [0, 0, 1.0]])
            try:
                rms, K, dist, rv, tv = cv2.fisheye.calibrate([obj.reshape(-1, 1, 3)] * len(views), imgs, size,
                                                             K0, np.zeros((4, 1)), flags=flags, criteria=TERM)
            except cv2.error:
                continue
            if np.isfinite(rms) and (best is None or rms < best[0]):
                best = (rms, K, dist, rv, tv)
            if rms < 2.0:
                break
        if best is None:
            raise CalibrationError("fisheye fit did not converge from any focal-length guess")
        rms, K, dist, rv, tv = best
        dist = dist.ravel()
    else:
        raise CalibrationError(f"unknown model {model!r}")
    per = [float(np.sqrt(np.mean(_errors(model, obj, v.corners, r, t, K, dist)))) for v, r, t in zip(views, rv, tv)]
    all_sq = np.concatenate([_errors(model, obj, v.corners, r, t, K, dist) for v, r, t in zip(views, rv, tv)])
    return ModelFit(model, K, dist, float(np.sqrt(np.mean(all_sq))), per, list(rv), list(tv))


def view_error_fixed(fit: ModelFit, view: BoardView, obj: np.ndarray) -> np.ndarray:
    """Squared reprojection errors of a view not used in the fit: intrinsics fixed, pose solved."""
    cam = CameraModel(*view.size, fit.K, fit.dist, fit.model)
    norm = cam.normalize(view.corners.reshape(-1, 2))
    ok, rvec, tvec = cv2.solvePnP(obj, norm, np.eye(3), None, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        return np.full(len(obj), 1e6)
    # Refine the pose in pixel space with the full model (Gauss-Newton on 6 parameters).
    for _ in range(10):
        uv = cam.project(obj, rvec, tvec)
        r = (uv - view.corners.reshape(-1, 2)).ravel()
        J = np.zeros((r.size, 6))
        for k in range(6):
            d = np.zeros(6)
            d[k] = 1e-6
            uv2 = cam.project(obj, rvec + d[:3, None], tvec + d[3:, None])
            J[:, k] = ((uv2 - uv).ravel()) / 1e-6
        step, *_ = np.linalg.lstsq(J, -r, rcond=None)
        rvec, tvec = rvec + step[:3, None], tvec + step[3:, None]
        if np.linalg.norm(step) < 1e-9:
            break
    return _errors(fit.model, obj, view.corners, rvec, tvec, fit.K, fit.dist)


def heldout_split(n: int) -> list[int]:
    """Indices of held-out views: every 4th view (at least 2 when there are ≥ 6 views)."""
    if n < MIN_VIEWS + 2:
        return [n - 1] if n > MIN_VIEWS else []
    idx = list(range(2, n, 4))
    return idx if len(idx) >= 2 else [1, n - 2]


def coverage_map(views: list[BoardView], size: tuple[int, int], grid=COVERAGE_GRID) -> np.ndarray:
    """Grid cells (rows × cols) → how many views' boards cover the cell's centre."""
    gw, gh = grid
    w, h = size
    cnt = np.zeros((gh, gw), np.int32)
    xs = (np.arange(gw) + 0.5) * w / gw
    ys = (np.arange(gh) + 0.5) * h / gh
    for v in views:
        hull = cv2.convexHull(v.corners.reshape(-1, 2))
        for j, y in enumerate(ys):
            for i, x in enumerate(xs):
                if cv2.pointPolygonTest(hull, (float(x), float(y)), False) >= 0:
                    cnt[j, i] += 1
    return cnt


def calibrate_views(views: list[BoardView], rejected: list[Rejected], board: tuple[int, int], square_mm: float,
                    model: str = "auto") -> CalibrationResult:
    """Fit (and for `auto`, choose) a model on detected views."""
    rejected = list(rejected)
    if views:
        size0 = views[0].size
        keep = []
        for v in views:
            if v.size != size0:
                rejected.append(Rejected(v.file, f"image size {v.size[0]}x{v.size[1]} differs from the "
                                                 f"first view's {size0[0]}x{size0[1]}"))
            else:
                keep.append(v)
        views = keep
    if len(views) < MIN_VIEWS:
        raise CalibrationError(f"too few usable views: {len(views)} (need at least {MIN_VIEWS}); "
                               + "; ".join(f"{r.file}: {r.reason}" for r in rejected[:8]))
    obj = board_object_points(board, square_mm)
    # Candidates in order of coefficient count, which breaks near-ties below.
    models = ["fisheye", "pinhole", "rational"] if model == "auto" else [model]
    # Drop outlier views (judged on a first all-view fit of the first candidate model).
    first = _safe_fit("rational" if model == "auto" else model, views, obj) or _safe_fit("rational", views, obj)
    if first is not None:
        med = float(np.median(first.per_view_px))
        limit = max(4.0 * med, 1.0)
        keep, dropped = [], 0
        for v, e in zip(views, first.per_view_px):
            if e > limit and len(views) - dropped - 1 >= MIN_VIEWS:
                dropped += 1
                rejected.append(Rejected(v.file, f"reprojection error {e:.2f} px is far above the "
                                                 f"median {med:.2f} px (limit {limit:.2f})"))
            else:
                keep.append(v)
        views = keep
    held = heldout_split(len(views))
    train = [v for i, v in enumerate(views) if i not in held]
    test = [views[i] for i in held]
    candidates, scored = {}, []
    for m in models:
        try:
            fit_tr = fit_model(m, train, obj) if test else None
            ho = float(np.sqrt(np.mean(np.concatenate([view_error_fixed(fit_tr, v, obj) for v in test])))) if test else float("nan")
            fit_all = fit_model(m, views, obj)
        except CalibrationError as exc:
            candidates[m] = {"error": str(exc)}
            continue
        candidates[m] = {"rms_px": round(fit_all.rms_px, 4), "heldout_rms_px": round(ho, 4)}
        scored.append((ho if test else fit_all.rms_px, m, fit_all, ho, fit_tr))
    if not scored:
        raise CalibrationError("no model could be fitted: " + "; ".join(f"{k}: {v['error']}" for k, v in candidates.items()))
    # Lowest held-out error; within 2 % prefer the model with fewer coefficients (listed first).
    best_score = min(s[0] for s in scored)
    choice = next(s for s in scored if s[0] <= best_score * 1.02 + 1e-9)
    _, m, fit_all, ho, fit_tr = choice
    size = views[0].size
    per_view = []
    for i, v in enumerate(views):
        e = (float(np.sqrt(np.mean(view_error_fixed(fit_tr, v, obj)))) if (fit_tr is not None and i in held)
             else fit_all.per_view_px[i])
        per_view.append({"file": v.file, "error_px": round(e, 4), "heldout": i in held})
    # Blurred views still calibrate, but users want to know (FACTS.md, calibration UX).
    sharp_med = float(np.median([v.sharpness for v in views]))
    warnings = [f"{v.file}: looks blurred (sharpness {v.sharpness:.0f} vs median {sharp_med:.0f})"
                for v in views if v.sharpness < 0.25 * sharp_med]
    cov = coverage_map(views, size)
    cam = CameraModel(size[0], size[1], fit_all.K, fit_all.dist, m, meta={
        "calibration": {"rms_px": round(fit_all.rms_px, 4), "heldout_rms_px": round(ho, 4),
                        "views_used": len(views), "board": f"{board[0]}x{board[1]}", "square_mm": square_mm,
                        "coverage": round(float((cov > 0).mean()), 4)}})
    return CalibrationResult(cam, m, fit_all.rms_px, ho, len(views), rejected, float((cov > 0).mean()), per_view,
                             candidates, cov, views, warnings)


def _safe_fit(m, views, obj):
    try:
        return fit_model(m, views, obj)
    except CalibrationError:
        return None


def calibrate_images(paths: list[str], board: tuple[int, int] = (15, 9), square_mm: float = 26.0,
                     model: str = "auto", progress: Callable[[str], None] | None = None,
                     skip_unreadable: bool = False) -> CalibrationResult:
    """Detect the board in every image and calibrate (raises CalibrationError).

    A file that is not a readable image is an input error (the whole calibration fails, so a
    typo or a truncated copy is noticed) unless `skip_unreadable`; a readable view without a
    detectable board is only rejected with its reason."""
    if model not in ("auto", "pinhole", "rational", "fisheye"):
        raise CalibrationError(f"--model {model!r}: choose auto, pinhole, rational or fisheye")
    if square_mm <= 0:
        raise CalibrationError(f"--square {square_mm}: must be a positive length in mm")
    views, rejected = [], []
    for p in paths:
        r = detect_board(p, board)
        if isinstance(r, Rejected) and r.unreadable and not skip_unreadable:
            raise CalibrationError(f"{r.file}: {r.reason} (pass --skip-unreadable to calibrate without it)")
        (views if isinstance(r, BoardView) else rejected).append(r)
        if progress:
            progress(p)
    return calibrate_views(views, rejected, board, square_mm, model)


def write_report_png(result: CalibrationResult, path: str | Path) -> None:
    """Corners of every view over the first image, per-view error bars, coverage map."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(16, 4.8))
    v0 = result.views[0]
    img = cv2.imdecode(np.fromfile(v0.file, np.uint8), cv2.IMREAD_GRAYSCALE) if Path(v0.file).exists() else None
    if img is not None:
        ax[0].imshow(img, cmap="gray")
    cmap = plt.get_cmap("tab20")
    for k, v in enumerate(result.views):
        c = v.corners.reshape(-1, 2)
        ax[0].plot(c[:, 0], c[:, 1], ".", ms=2, color=cmap(k % 20))
    ax[0].set_xlim(0, v0.size[0])
    ax[0].set_ylim(v0.size[1], 0)
    ax[0].set_title(f"corners of {result.views_used} views ({result.model})")
    errs = [p["error_px"] for p in result.per_view]
    cols = ["tab:orange" if p["heldout"] else "tab:blue" for p in result.per_view]
    ax[1].bar(range(len(errs)), errs, color=cols)
    ax[1].axhline(result.rms_px, color="k", lw=0.8, ls="--")
    ax[1].set_xlabel("view (orange: held out)")
    ax[1].set_ylabel("RMS reprojection error (px)")
    ax[1].set_title(f"RMS {result.rms_px:.3f} px, held-out {result.heldout_rms_px:.3f} px")
    im = ax[2].imshow(result.coverage_map, cmap="viridis",
                      extent=(0, v0.size[0], v0.size[1], 0), interpolation="nearest")
    fig.colorbar(im, ax=ax[2], label="views covering")
    ax[2].set_title(f"coverage {100 * result.coverage:.0f} % of the image")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)
