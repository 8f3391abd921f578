"""mkdocs hook: the committed results (``results/`` without run folders) join the site as ``results-data/``,
so the results pages link their JSON, plots and videos and ``mkdocs build --strict`` checks every link."""

from __future__ import annotations

from pathlib import Path

from mkdocs.structure.files import File, Files, InclusionLevel

from coe_mj.experiments.site import DATA


def on_files(files: Files, config) -> Files:
    results = Path(config["config_file_path"]).parent / "results"
    for path in sorted(results.rglob("*")):
        rel = path.relative_to(results)
        if path.is_file() and path.suffix in DATA and "runs" not in rel.parts:
            files.append(File.generated(config, f"results-data/{rel.as_posix()}", abs_src_path=str(path),
                                        inclusion=InclusionLevel.NOT_IN_NAV))
    return files
