"""Perception: synthetic aerial imagery, a compact U-Net segmenter, pluggable segmenters, dataset
label converters, and pixel metrics. Heavy modules (torch) are imported only when used:

    from semcov.perception.render import render_scene          # image + exact label mask
    from semcov.perception.segmenters import get_segmenter      # "unet" | "mask" | "yolo"
    from semcov.perception.convert import convert_mask          # RescueNet / FloodNet / satellite
    from semcov.perception.datasets import load_dataset         # users' labelled folders
    python -m semcov.perception train | evaluate | render | segment | speed | confidence | convert
"""
