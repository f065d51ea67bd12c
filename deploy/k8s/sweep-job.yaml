# An `offboard sweep` as a Kubernetes Indexed Job: one pod per shard, each writing
# /out/part-K.json to a shared volume; then `offboard sweep merge /out/part-*.json` anywhere.
# UNTESTED: no Kubernetes cluster on our machines (the Slurm form, deploy/slurm/sweep.sh, runs in
# CI on a real one-node Slurm). The image is yours: any image with the offboard binary on its PATH.
apiVersion: batch/v1
kind: Job
metadata:
  name: zuo-sweep
spec:
  completionMode: Indexed
  completions: 16
  parallelism: 16
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: YOUR-REGISTRY/zuo-quad-offboard:latest
          command: ["sh", "-c"]
          args:
            - >-
              offboard sweep --scenario /scenarios/s.toml
              --vary controller.f=1:50:1 --vary controller.k3=1:4:0.5
              --shard ${JOB_COMPLETION_INDEX}/16 --json --no-plots
              > /out/part-${JOB_COMPLETION_INDEX}.json
          resources:
            requests:
              cpu: "1"
          volumeMounts:
            - { name: out, mountPath: /out }
            - { name: scenarios, mountPath: /scenarios }
      volumes:
        - name: out
          persistentVolumeClaim: { claimName: zuo-sweep-out }
        - name: scenarios
          configMap: { name: zuo-sweep-scenario }
