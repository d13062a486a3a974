/* onnxruntime session setup. The environment is shared: onnxruntime allows one per process,
 * and sessions of many threads may use it at once. */
#define _POSIX_C_SOURCE 200809L
#include "session.h"

#include <pthread.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>

#include "error.h"

static pthread_mutex_t env_lock = PTHREAD_MUTEX_INITIALIZER;
static OrtEnv *shared_env;
static const OrtApi *shared_api;
static size_t env_users;

int er_ort_check(const OrtApi *api, OrtStatus *status, const char *what)
{
    if (!status)
        return ER_OK;
    er_fail(ER_EORT, "%s: onnxruntime: %s", what, api->GetErrorMessage(status));
    api->ReleaseStatus(status);
    return ER_EORT;
}

int er_ort_acquire(const OrtApi **api, OrtEnv **env)
{
    int rc = ER_OK;
    pthread_mutex_lock(&env_lock);
    if (env_users == 0) {
        const OrtApiBase *base = OrtGetApiBase();
        shared_api = base->GetApi(ORT_API_VERSION);
        if (!shared_api)
            rc = er_fail(ER_EORT, "onnxruntime %s is older than the C API %d this library was built for",
                         base->GetVersionString(), ORT_API_VERSION);
        else
            rc = er_ort_check(shared_api, shared_api->CreateEnv(ORT_LOGGING_LEVEL_WARNING, "edgeradar", &shared_env),
                              "creating the environment");
    }
    if (rc == ER_OK) {
        env_users++;
        *api = shared_api;
        *env = shared_env;
    }
    pthread_mutex_unlock(&env_lock);
    return rc;
}

void er_ort_release(void)
{
    pthread_mutex_lock(&env_lock);
    if (env_users > 0 && --env_users == 0) {
        shared_api->ReleaseEnv(shared_env);
        shared_env = NULL;
    }
    pthread_mutex_unlock(&env_lock);
}

/* Short provider names, as edgeradar_runtime.providers.SHORT_NAMES reads them (tests hold the two together). */
static const char *const SHORT_NAMES[][2] = {
    {"cpu", "CPUExecutionProvider"},         {"cuda", "CUDAExecutionProvider"},
    {"tensorrt", "TensorrtExecutionProvider"}, {"trt", "TensorrtExecutionProvider"},
    {"openvino", "OpenVINOExecutionProvider"}, {"rocm", "ROCMExecutionProvider"},
    {"coreml", "CoreMLExecutionProvider"},
};

static const char *full_name(const char *name)
{
    for (size_t i = 0; i < sizeof SHORT_NAMES / sizeof SHORT_NAMES[0]; i++)
        if (strcasecmp(name, SHORT_NAMES[i][0]) == 0)
            return SHORT_NAMES[i][1];
    return name;
}

/* A provider the caller named but this onnxruntime build cannot give is the caller's argument
 * refused (ER_EARG), as the Python runtime raises RuntimeInputError for it. */
static int append_provider(const OrtApi *api, OrtSessionOptions *so, const char *given, const char *where)
{
    const char *name = full_name(given);
    OrtStatus *st;
    if (strcmp(name, "CPUExecutionProvider") == 0)
        return ER_OK; /* always there, the fallback of every other */
    if (strcmp(name, "CUDAExecutionProvider") == 0) {
        OrtCUDAProviderOptionsV2 *cuda = NULL;
        if ((st = api->CreateCUDAProviderOptions(&cuda)) == NULL) {
            st = api->SessionOptionsAppendExecutionProvider_CUDA_V2(so, cuda);
            api->ReleaseCUDAProviderOptions(cuda);
        }
    } else if (strcmp(name, "TensorrtExecutionProvider") == 0) {
        OrtTensorRTProviderOptionsV2 *trt = NULL;
        if ((st = api->CreateTensorRTProviderOptions(&trt)) == NULL) {
            st = api->SessionOptionsAppendExecutionProvider_TensorRT_V2(so, trt);
            api->ReleaseTensorRTProviderOptions(trt);
        }
    } else {
        st = api->SessionOptionsAppendExecutionProvider(so, name, NULL, NULL, 0);
    }
    if (!st)
        return ER_OK;
    er_fail(ER_EARG, "%s: %s not in this onnxruntime build (onnxruntime: %s)", where, name, api->GetErrorMessage(st));
    api->ReleaseStatus(st);
    return ER_EARG;
}

/* Append each provider of a comma-separated list, in order. */
static int append_providers(const OrtApi *api, OrtSessionOptions *so, const char *list, const char *where)
{
    char name[128];
    while (list && *list) {
        size_t n = strcspn(list, ",");
        const char *start = list;
        list += n + (list[n] == ',');
        while (n && *start == ' ') {
            start++;
            n--;
        }
        while (n && start[n - 1] == ' ')
            n--;
        if (n == 0)
            continue;
        if (n >= sizeof name)
            return er_fail(ER_EARG, "%s: provider name longer than %zu characters", where, sizeof name - 1);
        memcpy(name, start, n);
        name[n] = '\0';
        int rc = append_provider(api, so, name, where);
        if (rc)
            return rc;
    }
    return ER_OK;
}

int er_ort_options(const OrtApi *api, const er_open_options *opts, const char *providers_from, OrtSessionOptions **out)
{
    OrtSessionOptions *so = NULL;
    int rc = er_ort_check(api, api->CreateSessionOptions(&so), "session options");
    if (rc == ER_OK)
        rc = er_ort_check(api, api->SetSessionGraphOptimizationLevel(so, ORT_ENABLE_ALL), "session options");
    if (rc == ER_OK) /* no spin-waiting after a run, as edgeradar_runtime.session_options (docs/export.md#speed) */
        rc = er_ort_check(api, api->AddSessionConfigEntry(so, "session.intra_op.allow_spinning", "0"),
                          "session options");
    if (rc == ER_OK && opts->intra_op_threads > 0)
        rc = er_ort_check(api, api->SetIntraOpNumThreads(so, opts->intra_op_threads), "session options");
    if (rc == ER_OK)
        rc = append_providers(api, so, opts->providers, providers_from);
    if (rc != ER_OK && so) {
        api->ReleaseSessionOptions(so);
        so = NULL;
    }
    *out = so;
    return rc;
}

int er_ort_describe(const OrtApi *api, const OrtValue *value, ONNXTensorElementDataType *type, size_t *elements,
                    int64_t dims[8], size_t *ndim)
{
    OrtTensorTypeAndShapeInfo *info = NULL;
    int rc = er_ort_check(api, api->GetTensorTypeAndShape(value, &info), "reading an output");
    if (rc)
        return rc;
    OrtStatus *st = api->GetTensorElementType(info, type);
    if (!st)
        st = api->GetTensorShapeElementCount(info, elements);
    if (!st)
        st = api->GetDimensionsCount(info, ndim);
    if (!st && *ndim <= 8) /* callers refuse more axes than they expect */
        st = api->GetDimensions(info, dims, *ndim);
    api->ReleaseTensorTypeAndShapeInfo(info);
    return er_ort_check(api, st, "reading an output");
}
