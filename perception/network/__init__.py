"""The organ segmentation network: torchvision's Mask R-CNN on RGB frames, its checkpoints, training on COCO data
(synthetic renders or labelled photos), its COCO and organ-level evaluation, and the ``Segmenter`` that runs it.

``model`` builds the architectures (``ARCHITECTURES``), ``checkpoint`` saves and loads them with the class list and
input size they were trained with, ``coco`` reads a COCO instance-segmentation folder, ``training`` trains,
``evaluation`` scores, ``segmenter`` segments frames, ``overlay`` draws masks for a person to look at.
"""
