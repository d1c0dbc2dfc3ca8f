# Alerts on scalestaind's metrics (service/common/metrics.hpp lists them). The job label is the scrape job of
# scalestain-scrape.yml.
groups:
  - name: scalestain
    rules:
      - alert: ScalestainDown
        expr: up{job="scalestain"} == 0
        for: 2m
        labels:
          severity: critical
        annotations:
          summary: "scalestaind on {{ $labels.instance }} is down"
          description: "Prometheus has not scraped /metrics for 2 minutes: slides sent now are refused at the TCP level and no derived series are produced."

      - alert: ScalestainJobsFailing
        # scalestain_jobs{state="failed"} is a gauge of failed jobs in the index; it only grows when a
        # conversion used up jobs.max_attempts.
        expr: delta(scalestain_jobs{state="failed"}[30m]) > 0
        labels:
          severity: warning
        annotations:
          summary: "Scale Stain conversions are failing on {{ $labels.instance }}"
          description: "{{ $value }} more job(s) failed in the last 30 minutes; GET /api/v1/jobs?state=failed gives the reasons."

      - alert: ScalestainOutboxGrowing
        # Derived instances pile up when a destination is down or refuses them.
        expr: scalestain_outbox_depth > 0 and delta(scalestain_outbox_depth[15m]) > 0
        for: 15m
        labels:
          severity: warning
        annotations:
          summary: "Scale Stain outbox on {{ $labels.instance }} has grown for 15 minutes"
          description: "{{ $value }} instance(s) wait to be sent; check that the destinations are reachable and the daemon's log for failed sends."

      - alert: ScalestainSendFailures
        expr: increase(scalestain_send_failures_total[10m]) > 0
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "C-STORE to a destination keeps failing on {{ $labels.instance }}"
          description: "{{ $value }} failed send attempt(s) in the last 10 minutes; the outbox retries with backoff, nothing is dropped."

      - alert: ScalestainDeliveryGaveUp
        # An outbox entry ended failed: the peer accepts no context we can send (a permanent refusal), the
        # file cannot be decoded for it, or outbox.max_attempts ran out. Nothing retries it any more.
        expr: increase(scalestain_outbox_failed_total[30m]) > 0
        labels:
          severity: critical
        annotations:
          summary: "Scale Stain gave up delivering to a destination on {{ $labels.instance }} ({{ $labels.reason }})"
          description: "{{ $value }} derived instance(s) were not delivered in the last 30 minutes and will not be retried; GET /api/v1/jobs shows each job's deliveries and the last failure's reason."

      - alert: ScalestainDicomHandshakeTimeouts
        # Connections to the DICOM port that send no complete association request within
        # dicom.association_timeout_seconds: a misconfigured or broken peer, a port scan or a slow attack.
        # Each holds one of dicom.max_associations slots until it times out (/readyz fails when all are).
        expr: increase(scalestain_dicom_handshake_timeouts_total[15m]) > 10
        labels:
          severity: warning
        annotations:
          summary: "DICOM connections without an association request on {{ $labels.instance }}"
          description: "{{ $value }} connection(s) timed out before their A-ASSOCIATE-RQ in the last 15 minutes; the daemon's event=handshake_failed lines name the peers."

      - alert: ScalestainDicomTlsHandshakeFailures
        # Connections to the DICOM TLS port whose TLS handshake failed: peers still sending plain DICOM, client
        # certificates missing, expired or from another CA, or a scan. Nothing of theirs reached the node.
        expr: increase(scalestain_dicom_tls_handshake_failures_total[15m]) > 10
        labels:
          severity: warning
        annotations:
          summary: "Failed DICOM TLS handshakes on {{ $labels.instance }}"
          description: "{{ $value }} connection(s) failed their TLS handshake in the last 15 minutes; the daemon's event=handshake_failed tls=true lines name the peers and the reason."

      - alert: ScalestainDiskNearlyFull
        # Below storage.min_free_bytes (1 GiB by default) the daemon refuses instances (0xA700); warn at 5 GiB.
        expr: scalestain_storage_bytes_free < 5 * 1024 * 1024 * 1024
        for: 5m
        labels:
          severity: critical
        annotations:
          summary: "Scale Stain storage on {{ $labels.instance }} is nearly full"
          description: "{{ $value | humanize1024 }}B free; incoming slides will be refused with 'out of resources' once free space is below storage.min_free_bytes."

      - alert: ScalestainStorageFault
        # A conversion met a storage fault (storage read-only or not permitted, disk or quota full, index
        # failing): its job went back to the queue with no attempt spent and is retried with backoff
        # (jobs.fault_retry_*_seconds); the gauge drops to 0 when a job succeeds again. /readyz says which fault.
        expr: scalestain_storage_fault == 1
        for: 5m
        labels:
          severity: critical
        annotations:
          summary: "Scale Stain storage on {{ $labels.instance }} cannot take the conversions' writes"
          description: "Conversion jobs have been held back by a storage fault for 5 minutes; GET /readyz gives the reason (read-only, permission denied, disk full, index failing). They resume on their own once it is fixed."
