"""SMPLX-Lite: multi-view captures of people to a research-grade avatar dataset.

The library behind the Snakemake workflow; it never imports Snakemake. Modules:
`io` (cameras, images, meshes, capture layout), `body` (model file, LBS, converters), `workflow` (glue helpers for
rule scripts: logging, progress, frame chunks).
"""

__version__ = "0.1.0"
