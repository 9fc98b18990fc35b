"""The campaign files shipped with the package, found by name (``spacemanip campaign run paper_envelope``)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["campaign_path", "packaged_campaigns"]


def packaged_campaigns() -> Path:
    """The folder of the campaigns shipped with the package: ``spacemanip/campaigns`` in a wheel, ``campaigns/``
    at the top of a checkout (``pyproject.toml`` maps one onto the other, as it does ``generated/``)."""
    here = Path(__file__).resolve().parent.parent
    installed, checkout = here / "campaigns", here.parent / "campaigns"
    return installed if installed.is_dir() else checkout


def campaign_path(name: str | Path) -> Path:
    """A campaign file: ``name`` itself when it is a file, else the packaged campaign of that name.

    Parameters
    ----------
    name
        A path, or a packaged campaign's name with or without ``.toml`` (``paper_envelope``).

    Examples
    --------
    >>> campaign_path("paper_envelope").name
    'paper_envelope.toml'
    """
    path = Path(name)
    if path.is_file() or path.parent != Path("."):
        return path
    shipped = packaged_campaigns() / (path.name if path.suffix == ".toml" else f"{path.name}.toml")
    if shipped.is_file():
        return shipped
    known = ", ".join(sorted(p.stem for p in packaged_campaigns().glob("*.toml") if not p.stem.endswith("_gains")))
    raise ValueError(f"campaign {str(name)!r}: no such file, nor a packaged campaign (packaged: {known})")
