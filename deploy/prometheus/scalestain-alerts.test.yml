# Unit tests of scalestain-alerts.yml: `promtool test rules scalestain-alerts.test.yml` (run by
# tests/integration/test_deploy_files.py). Each alert is shown firing on a series that should raise it and
# staying silent on a healthy one.
rule_files:
  - scalestain-alerts.yml

evaluation_interval: 1m

tests:
  - name: daemon down for 2 minutes
    interval: 1m
    input_series:
      - series: 'up{job="scalestain", instance="a:8080"}'
        values: "1 1 0 0 0 0"
      - series: 'up{job="scalestain", instance="b:8080"}'
        values: "1 1 1 1 1 1"
    alert_rule_test:
      - eval_time: 3m
        alertname: ScalestainDown
        exp_alerts: []
      - eval_time: 5m
        alertname: ScalestainDown
        exp_alerts:
          - exp_labels: {severity: critical, job: scalestain, instance: "a:8080"}
            exp_annotations:
              summary: "scalestaind on a:8080 is down"
              description: "Prometheus has not scraped /metrics for 2 minutes: slides sent now are refused at the TCP level and no derived series are produced."

  - name: failed jobs increasing
    interval: 1m
    input_series:
      - series: 'scalestain_jobs{job="scalestain", instance="a:8080", state="failed"}'
        values: "2x30 3x5"
      - series: 'scalestain_jobs{job="scalestain", instance="a:8080", state="done"}'
        values: "0+1x35"
    alert_rule_test:
      - eval_time: 30m
        alertname: ScalestainJobsFailing
        exp_alerts: []
      - eval_time: 33m
        alertname: ScalestainJobsFailing
        exp_alerts:
          - exp_labels: {severity: warning, job: scalestain, instance: "a:8080", state: failed}
            exp_annotations:
              summary: "Scale Stain conversions are failing on a:8080"
              description: "1 more job(s) failed in the last 30 minutes; GET /api/v1/jobs?state=failed gives the reasons."

  - name: a delivery given up alerts at once, with its reason
    interval: 1m
    input_series:
      - series: 'scalestain_outbox_failed_total{job="scalestain", instance="a:8080", reason="no_presentation_context"}'
        values: "0x10 3x20"
    alert_rule_test:
      - eval_time: 10m
        alertname: ScalestainDeliveryGaveUp
        exp_alerts: []
      - eval_time: 12m
        alertname: ScalestainDeliveryGaveUp
        exp_alerts:
          - exp_labels: {severity: critical, job: scalestain, instance: "a:8080", reason: no_presentation_context}
            exp_annotations:
              summary: "Scale Stain gave up delivering to a destination on a:8080 (no_presentation_context)"
              description: "3 derived instance(s) were not delivered in the last 30 minutes and will not be retried; GET /api/v1/jobs shows each job's deliveries and the last failure's reason."

  - name: outbox growing for 15 minutes, not a short burst
    interval: 1m
    input_series:
      - series: 'scalestain_outbox_depth{job="scalestain", instance="a:8080"}'
        values: "0x15 10+10x24"
      - series: 'scalestain_outbox_depth{job="scalestain", instance="b:8080"}'
        values: "0 50 100 0x37"
    alert_rule_test:
      - eval_time: 20m
        alertname: ScalestainOutboxGrowing
        exp_alerts: []
      - eval_time: 35m
        alertname: ScalestainOutboxGrowing
        exp_alerts:
          - exp_labels: {severity: warning, job: scalestain, instance: "a:8080"}
            exp_annotations:
              summary: "Scale Stain outbox on a:8080 has grown for 15 minutes"
              description: "200 instance(s) wait to be sent; check that the destinations are reachable and the daemon's log for failed sends."

  - name: send failures
    interval: 1m
    input_series:
      - series: 'scalestain_send_failures_total{job="scalestain", instance="a:8080"}'
        values: "0+1x30"
      - series: 'scalestain_send_failures_total{job="scalestain", instance="b:8080"}'
        values: "7x30"
    alert_rule_test:
      - eval_time: 25m
        alertname: ScalestainSendFailures
        exp_alerts:
          - exp_labels: {severity: warning, job: scalestain, instance: "a:8080"}
            exp_annotations:
              summary: "C-STORE to a destination keeps failing on a:8080"
              description: "10 failed send attempt(s) in the last 10 minutes; the outbox retries with backoff, nothing is dropped."

  - name: disk nearly full
    interval: 1m
    input_series:
      - series: 'scalestain_storage_bytes_free{job="scalestain", instance="a:8080"}'
        values: "2147483648x10"
      - series: 'scalestain_storage_bytes_free{job="scalestain", instance="b:8080"}'
        values: "107374182400x10"
    alert_rule_test:
      - eval_time: 2m
        alertname: ScalestainDiskNearlyFull
        exp_alerts: []
      - eval_time: 8m
        alertname: ScalestainDiskNearlyFull
        exp_alerts:
          - exp_labels: {severity: critical, job: scalestain, instance: "a:8080"}
            exp_annotations:
              summary: "Scale Stain storage on a:8080 is nearly full"
              description: "2GiB free; incoming slides will be refused with 'out of resources' once free space is below storage.min_free_bytes."

  - name: many DICOM handshake timeouts
    interval: 1m
    input_series:
      - series: 'scalestain_dicom_handshake_timeouts_total{job="scalestain", instance="a:8080"}'
        values: "0+2x20"
      - series: 'scalestain_dicom_handshake_timeouts_total{job="scalestain", instance="b:8080"}'
        values: "0x10 3x10"
    alert_rule_test:
      - eval_time: 4m
        alertname: ScalestainDicomHandshakeTimeouts
        exp_alerts: []
      - eval_time: 15m
        alertname: ScalestainDicomHandshakeTimeouts
        exp_alerts:
          - exp_labels: {severity: warning, job: scalestain, instance: "a:8080"}
            exp_annotations:
              summary: "DICOM connections without an association request on a:8080"
              description: "30 connection(s) timed out before their A-ASSOCIATE-RQ in the last 15 minutes; the daemon's event=handshake_failed lines name the peers."

  - name: many failed DICOM TLS handshakes
    interval: 1m
    input_series:
      - series: 'scalestain_dicom_tls_handshake_failures_total{job="scalestain", instance="a:8080"}'
        values: "0+2x20"
      - series: 'scalestain_dicom_tls_handshake_failures_total{job="scalestain", instance="b:8080"}'
        values: "0x10 3x10"
    alert_rule_test:
      - eval_time: 4m
        alertname: ScalestainDicomTlsHandshakeFailures
        exp_alerts: []
      - eval_time: 15m
        alertname: ScalestainDicomTlsHandshakeFailures
        exp_alerts:
          - exp_labels: {severity: warning, job: scalestain, instance: "a:8080"}
            exp_annotations:
              summary: "Failed DICOM TLS handshakes on a:8080"
              description: "30 connection(s) failed their TLS handshake in the last 15 minutes; the daemon's event=handshake_failed tls=true lines name the peers and the reason."

  - name: a storage fault that lasts 5 minutes
    interval: 1m
    input_series:
      - series: 'scalestain_storage_fault{job="scalestain", instance="a:8080"}'
        values: "0 0 1 1 1 1 1 1 1 0"
      - series: 'scalestain_storage_fault{job="scalestain", instance="b:8080"}'
        values: "0 1 1 0 0 0 0 0 0 0"
    alert_rule_test:
      - eval_time: 5m
        alertname: ScalestainStorageFault
        exp_alerts: []
      - eval_time: 7m
        alertname: ScalestainStorageFault
        exp_alerts:
          - exp_labels: {severity: critical, job: scalestain, instance: "a:8080"}
            exp_annotations:
              summary: "Scale Stain storage on a:8080 cannot take the conversions' writes"
              description: "Conversion jobs have been held back by a storage fault for 5 minutes; GET /readyz gives the reason (read-only, permission denied, disk full, index failing). They resume on their own once it is fixed."
      - eval_time: 9m
        alertname: ScalestainStorageFault
        exp_alerts: []
