"""Get the three reference clips into a folder, verifying each file's SHA-256.

Either download from Unitree's dataset (``DATASET_URL``) or copy from a local folder. Files are
written to a temporary name and renamed only after their hash matched, so a folder never holds a
partial or wrong clip under a clip's name.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import urllib.error
import urllib.request
from pathlib import Path

from sdamp.motions.dataset import CLIP_NAMES, CLIP_SHA256, DATASET_URL, clip_filename

DOWNLOAD_TIMEOUT_S = 30.0


class FetchError(RuntimeError):
    """A clip could not be fetched or has the wrong hash; the message names the file."""


def sha256_of(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def verified(path: Path, name: str) -> bool:
    """Whether ``path`` exists and has clip ``name``'s published SHA-256."""
    return path.is_file() and sha256_of(path) == CLIP_SHA256[name]


def _install(tmp: Path, dest: Path, name: str, origin: str) -> None:
    got = sha256_of(tmp)
    if got != CLIP_SHA256[name]:
        tmp.unlink(missing_ok=True)
        raise FetchError(f"{origin}: sha256 {got} does not match the published {CLIP_SHA256[name]} of {dest.name}")
    os.replace(tmp, dest)


def copy_clip(name: str, src_dir: Path, out_dir: Path) -> Path:
    """Copy ``src_dir/NAME.csv`` to ``out_dir`` after checking its hash. Raises FetchError."""
    src = Path(src_dir) / clip_filename(name)
    if not src.is_file():
        raise FetchError(f"{src}: not found (expected the clip {clip_filename(name)} in {src_dir})")
    dest = Path(out_dir) / clip_filename(name)
    tmp = dest.with_name(dest.name + ".part")
    shutil.copyfile(src, tmp)
    _install(tmp, dest, name, str(src))
    return dest


def download_clip(name: str, out_dir: Path, base_url: str = DATASET_URL, timeout_s: float = DOWNLOAD_TIMEOUT_S) -> Path:
    """Download ``base_url + NAME.csv`` to ``out_dir`` after checking its hash. Raises FetchError
    naming the URL when the server is unreachable or answers with an error."""
    url = base_url.rstrip("/") + "/" + clip_filename(name)
    dest = Path(out_dir) / clip_filename(name)
    tmp = dest.with_name(dest.name + ".part")
    try:
        with urllib.request.urlopen(url, timeout=timeout_s) as resp, open(tmp, "wb") as f:
            shutil.copyfileobj(resp, f)
    except (urllib.error.URLError, OSError, ValueError) as e:
        tmp.unlink(missing_ok=True)
        reason = getattr(e, "reason", e)
        raise FetchError(f"{url}: download of {clip_filename(name)} failed ({reason}); without internet, "
                         "copy the clips from a local folder: tools/motions.py fetch --from DIR") from None
    _install(tmp, dest, name, url)
    return dest


def fetch(out_dir: Path, src_dir: Path | None = None, base_url: str = DATASET_URL, force: bool = False,
          quiet_if_present: bool = False, log=print) -> list[Path]:
    """Make ``out_dir`` hold the three clips with their published hashes.

    A clip already present with the right hash is kept (unless ``force``); others are copied from
    ``src_dir`` or, when it is None, downloaded from ``base_url``. With ``quiet_if_present`` and all
    three present, prints one line and does nothing else. Raises FetchError naming the file.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    dests = [out_dir / clip_filename(n) for n in CLIP_NAMES]
    present = [not force and verified(d, n) for d, n in zip(dests, CLIP_NAMES)]
    if quiet_if_present and all(present):
        log(f"motions: {len(CLIP_NAMES)} clips present in {out_dir} (sha256 verified), nothing to do")
        return dests
    for name, dest, ok in zip(CLIP_NAMES, dests, present):
        if ok:
            log(f"motions: {dest.name}: present, sha256 verified")
            continue
        if src_dir is not None:
            copy_clip(name, Path(src_dir), out_dir)
            log(f"motions: {dest.name}: copied from {src_dir}, sha256 verified")
        else:
            download_clip(name, out_dir, base_url)
            log(f"motions: {dest.name}: downloaded from {base_url}, sha256 verified")
    return dests
