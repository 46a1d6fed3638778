# Training records for the learned warm start as a Kubernetes Indexed Job: pod I of K makes the
# chunks c with c mod K = I (JOB_COMPLETION_INDEX, and --shards K which must equal
# `completions`), into one shared volume. Re-running the Job resumes: complete chunks are
# skipped. The image holds the release `bomp` binary.
#
#   kubectl apply -f docs/cluster/k8s-dataset-job.yaml
apiVersion: batch/v1
kind: Job
metadata:
  name: bomp-dataset
spec:
  completionMode: Indexed
  completions: 32
  parallelism: 32
  backoffLimit: 64
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: bomp
          image: bomp:latest          # FROM debian, COPY target/release/bomp /usr/local/bin/
          command: ["bomp", "-q", "dataset", "generate", "--count", "42000", "--seed", "0",
                    "--out", "/data/dataset-s0", "--shards", "32", "--threads", "1"]
          env:
            - name: BOMP_GIT_COMMIT
              value: "set-me-to-the-commit-of-the-image"
          resources:
            requests: { cpu: "1", memory: 1Gi }
            limits: { cpu: "1", memory: 1Gi }
          volumeMounts:
            - { name: data, mountPath: /data }
      volumes:
        - name: data
          persistentVolumeClaim: { claimName: bomp-dataset }   # ReadWriteMany
