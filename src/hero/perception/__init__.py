"""Perception: language → detection → segmentation → grasp proposals → selection → Dex-3 retargeting.

Each stage sits behind a small interface with an embedded default (simulator-backed detection and
segmentation, a geometric antipodal grasp sampler) and real models (Grounding DINO / OWLv2, SAM / SAM-3,
AnyGrasp) that load from local directories. Heavy libraries (torch, transformers) are imported lazily.
"""
