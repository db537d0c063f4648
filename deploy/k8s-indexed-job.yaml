# A sharded auvnav study as a Kubernetes Indexed Job (docs/scaling.md). Pod k (k = 0 … N−1,
# the JOB_COMPLETION_INDEX Kubernetes sets in every pod of an Indexed Job) computes shard k+1
# of N into the shared volume; `auvnav merge /shards/shard-* --out /shards/merged` combines them
# when the Job is complete (scripts/shard-k8s.sh does both). Replace __SHARDS__ with N and
# __ARGS__ with the study's arguments as quoted YAML strings (the script does), or edit by hand:
#   args: ["paper", "--runs", "1000000", "--noise", "mismatched"]
apiVersion: batch/v1
kind: Job
metadata:
  name: auvnav-shards
spec:
  completionMode: Indexed
  completions: __SHARDS__
  parallelism: __SHARDS__
  backoffLimitPerIndex: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: auvnav:latest
          # sh -c SCRIPT auvnav ARGS…: the study's arguments (args) are "$@" of the script.
          command:
            - sh
            - -c
            - 'exec auvnav "$@" --shard $((JOB_COMPLETION_INDEX + 1))/__SHARDS__ --out /shards/shard-$((JOB_COMPLETION_INDEX + 1)) --force'
            - auvnav
          args: [__ARGS__]
          resources:
            requests: {cpu: "2", memory: "256Mi"}
            limits: {memory: "512Mi"}
          volumeMounts:
            - {name: shards, mountPath: /shards}
      volumes:
        - name: shards
          persistentVolumeClaim:
            claimName: auvnav-shards
