"""Output files of the recording tools: never the input, never half-written."""

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def check_output(source: Path, output: Path, overwrite: bool) -> None:
    """Refuse an output that is the source file, or that exists unless ``overwrite``."""
    same = output.resolve() == source.resolve() or (
        output.exists() and source.exists() and os.path.samefile(source, output)
    )
    if same:
        raise ValueError(f"output {output} is the input {source}; choose another output path")
    if output.exists() and not overwrite:
        raise FileExistsError(f"output {output} exists; pass --force to replace it")


@contextmanager
def atomic_output(output: Path) -> Iterator[Path]:
    """A temporary path beside ``output`` that replaces it only if the block succeeds; the
    output gets the mode of any new file under the user's umask (mkstemp's are 0600)."""
    output.parent.mkdir(parents=True, exist_ok=True)
    descriptor, name = tempfile.mkstemp(
        prefix=f".{output.name}.", suffix=".part", dir=output.parent
    )
    os.close(descriptor)
    partial = Path(name)
    try:
        yield partial
        os.chmod(partial, 0o666 & ~_umask())
        os.replace(partial, output)
    finally:
        partial.unlink(missing_ok=True)


def _umask() -> int:
    """The process's umask (reading it means setting it, so it is set straight back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
