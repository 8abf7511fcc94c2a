# The MonoDGP configs in OpenMMLab's model-index format. No entry has
# Results or Weights: no model has been trained with this plugin yet
# (README.md, Status). The authors' own KITTI numbers are in README.md.
Collections:
  - Name: MonoDGP
    Metadata:
      Training Data: KITTI
      Training Techniques:
        - AdamW
      Architecture:
        - RegionSegmentationHead
        - VisualEncoder
        - VisualDecoder2D
        - MonoDGPDepthPredictor
        - DepthGuidedDecoder3D
        - MonoDGPHead
        - GeometryErrorCoder
    Paper:
      URL: https://arxiv.org/abs/2410.19590
      Title: 'MonoDGP: Monocular 3D Object Detection with Decoupled-Query and Geometry-Error Priors'
    README: projects/MonoDGP/README.md

Models:
  - Name: monodgp_kitti
    In Collection: MonoDGP
    Config: projects/MonoDGP/configs/monodgp_kitti.py
    Metadata:
      Training Data: KITTI
      Backbone: ResNet-50
      Epochs: 250
      Batch Size: 8
      Input Size: 1280x384
  - Name: monodgp_kitti_3class
    In Collection: MonoDGP
    Config: projects/MonoDGP/configs/monodgp_kitti_3class.py
    Metadata:
      Training Data: KITTI
      Backbone: ResNet-50
      Epochs: 250
      Batch Size: 8
      Input Size: 1280x384
  - Name: monodgp_waymo
    In Collection: MonoDGP
    Config: projects/MonoDGP/configs/monodgp_waymo.py
    Metadata:
      Training Data: Waymo
      Backbone: ResNet-50
      Epochs: 250
      Batch Size: 8
      Input Size: 768x512
  - Name: monodgp_demo
    In Collection: MonoDGP
    Config: projects/MonoDGP/configs/monodgp_demo.py
    Metadata:
      Training Data: synthetic KITTI-format demo set
      Backbone: ResNet-18, half width
      Epochs: 22
      Batch Size: 4
      Input Size: 384x128
  - Name: monodgp_r18_kitti
    In Collection: MonoDGP
    Config: projects/MonoDGP/configs/backbones/monodgp_r18_kitti.py
    Metadata:
      Training Data: KITTI
      Backbone: ResNet-18
      Epochs: 250
      Batch Size: 8
      Input Size: 1280x384
  - Name: monodgp_r34_kitti
    In Collection: MonoDGP
    Config: projects/MonoDGP/configs/backbones/monodgp_r34_kitti.py
    Metadata:
      Training Data: KITTI
      Backbone: ResNet-34
      Epochs: 250
      Batch Size: 8
      Input Size: 1280x384
  - Name: monodgp_r101_kitti
    In Collection: MonoDGP
    Config: projects/MonoDGP/configs/backbones/monodgp_r101_kitti.py
    Metadata:
      Training Data: KITTI
      Backbone: ResNet-101
      Epochs: 250
      Batch Size: 8
      Input Size: 1280x384
  - Name: monodgp_regnetx-3.2gf_kitti
    In Collection: MonoDGP
    Config: projects/MonoDGP/configs/backbones/monodgp_regnetx-3.2gf_kitti.py
    Metadata:
      Training Data: KITTI
      Backbone: RegNetX-3.2GF
      Epochs: 250
      Batch Size: 8
      Input Size: 1280x384
  - Name: monodgp_swin-t_kitti
    In Collection: MonoDGP
    Config: projects/MonoDGP/configs/backbones/monodgp_swin-t_kitti.py
    Metadata:
      Training Data: KITTI
      Backbone: Swin-T
      Epochs: 250
      Batch Size: 8
      Input Size: 1280x384
