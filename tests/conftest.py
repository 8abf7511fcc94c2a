# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
import os
import sys

# tests import their shared helpers (model_utils) by module name
sys.path.insert(0, os.path.dirname(__file__))
