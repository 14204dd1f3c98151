# A Kubernetes Indexed Job running one rulesim batch grid in 8 shards.
# Each pod runs `rulesim batch --shards 8`; the shard index comes from JOB_COMPLETION_INDEX,
# which Kubernetes sets in every pod of an Indexed Job. Results land on a shared volume as
# results-shard-<i>-of-8.csv / .parquet; merge them afterwards with
#   rulesim report /results/results-shard-*.csv --out /results
# A pod that is restarted resumes its shard (finished rows are skipped).
#
# Evaluation daemons instead: a StatefulSet of N pods, each running
#   rulesim evald --instance evald --data-dir /data   (a volume of its own per pod)
# and shard i of a grid submitted inside pod i (`kubectl exec`):
#   rulesim jobs submit grids/paper.toml --shard i/N --daemon evald
# (the daemon's control service is shared memory: submit from inside the pod).
#
# Build an image with the rulesim binary and the scenario sets, e.g.
#   FROM debian:bookworm-slim
#   COPY target/release/rulesim /usr/local/bin/rulesim
#   COPY scenarios /opt/rulesim/scenarios
#   COPY grids /opt/rulesim/grids
#   WORKDIR /opt/rulesim
apiVersion: batch/v1
kind: Job
metadata:
  name: rulesim-paper-grid
spec:
  completionMode: Indexed
  completions: 8
  parallelism: 8
  backoffLimitPerIndex: 3
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: rulesim
          image: registry.example.org/rulesim:latest
          workingDir: /opt/rulesim
          command: ["rulesim", "batch", "--grid", "/opt/rulesim/grids/paper.toml",
                    "--shards", "8", "--workers", "2", "--out", "/results", "--json"]
          resources:
            requests: {cpu: "2", memory: "2Gi"}
            limits: {cpu: "2", memory: "4Gi"}
          volumeMounts:
            - {name: results, mountPath: /results}
            # iceoryx2 shared memory between the server and planner processes of the pod
            - {name: dshm, mountPath: /dev/shm}
      volumes:
        - name: results
          persistentVolumeClaim: {claimName: rulesim-results}
        - name: dshm
          emptyDir: {medium: Memory, sizeLimit: 512Mi}
