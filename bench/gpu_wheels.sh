#!/usr/bin/env bash
# Fetch, on this (networked) machine, the wheels the GPU machine lacks into .whl/ (ignored by
# git): its image has Python 3.12 with CUDA PyTorch, pandas, h5py, tqdm, typer, jinja2 and
# imageio, but no gymnasium, MuJoCo, Minari or SB3, and no network. `bench/gpu.sh` installs them.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p .whl
pip=(python3 -m pip download --no-deps --only-binary=:all: --python-version 3.12
     --implementation cp --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64
     --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64
     --platform manylinux1_x86_64 -d .whl)
"${pip[@]}" gymnasium==1.4.0 farama-notifications==0.0.6 minari==0.5.4 \
    mujoco==4.0.1 mujoco-core==4.0.1 mujoco-studio==4.0.1 mujoco-studio-wasm==4.0.1 \
    glfw==2.11.1 pyopengl==3.1.10 websockets==17.4 gymnasium-robotics==1.4.2 pettingzoo==1.28.0 \
    stable-baselines3==2.9.2
du -sh .whl
