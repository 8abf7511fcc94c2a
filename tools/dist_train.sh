#!/usr/bin/env bash
# Copyright (c) MonoDGP-mmdet3d contributors. All rights reserved.
# Distributed training with torchrun (mirrors mmdet3d's tools/dist_train.sh).
#   bash tools/dist_train.sh CONFIG GPUS [ARGS of tools/train.py]
# Multi-node: NNODES, NODE_RANK, MASTER_ADDR and PORT from the environment.

CONFIG=$1
GPUS=$2
NNODES=${NNODES:-1}
NODE_RANK=${NODE_RANK:-0}
PORT=${PORT:-29500}
MASTER_ADDR=${MASTER_ADDR:-"127.0.0.1"}

PYTHONPATH="$(dirname "$0")/..":$PYTHONPATH \
torchrun \
    --nnodes=$NNODES \
    --node_rank=$NODE_RANK \
    --master_addr=$MASTER_ADDR \
    --nproc_per_node=$GPUS \
    --master_port=$PORT \
    $(dirname "$0")/train.py \
    "$CONFIG" \
    --launcher pytorch "${@:3}"
