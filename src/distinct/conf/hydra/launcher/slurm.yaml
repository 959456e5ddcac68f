# SLURM through submitit (pip install -e '.[slurm]'): every sweep point is one SLURM job.
#   python train.py -m hydra/launcher=slurm hydra.launcher.partition=<yours> seed=0,1,2
# Multi-GPU / multi-node DDP: tasks_per_node = GPUs per node, and the trainer must agree:
#   trainer=ddp trainer.devices=4 trainer.num_nodes=2 \
#   hydra.launcher.nodes=2 hydra.launcher.tasks_per_node=4 hydra.launcher.gpus_per_node=4
# Lightning reads ranks from the SLURM environment. Outputs go to hydra.sweep.dir.
defaults:
  - submitit_slurm

timeout_min: 240
nodes: 1
tasks_per_node: 1
gpus_per_node: 1
cpus_per_task: 8
mem_gb: 32
partition: null
signal_delay_s: 120     # SIGUSR1 this long before the time limit
max_num_timeout: 0      # resubmissions after a timeout (resume with ckpt_path=.../last.ckpt)
